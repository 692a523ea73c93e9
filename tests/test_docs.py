"""The code in the README and the how-tos runs as written."""

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), re.S)


@pytest.mark.parametrize("doc", ["README.md", "docs/howto-new-task.md"])
def test_python_blocks_run(doc):
    blocks = python_blocks(ROOT / doc)
    assert blocks, f"{doc} has no python example"
    for code in blocks:
        exec(compile(code, doc, "exec"), {})


def test_the_howto_task_works_as_a_set_based_task():
    import uvms
    from uvms.control import CameraTask, JointTask, Level, RobustPolicy, SetBasedController, SetBasedTask, TaskReference

    namespace = {}
    exec(python_blocks(ROOT / "docs/howto-new-task.md")[0], namespace)
    model = uvms.load_vehicle("aiauv")
    c_shape = np.radians([45, 0, 45, 0, 45, 0, 45, 0])
    q = model.neutral_configuration()
    q[7:] = c_shape
    q[2] = 28.5  # 1.5 m above the seabed at 30 m, inside the 2 m bound
    zeta = np.zeros(model.nv)
    zeta[2] = 0.3  # sinking
    ctl = SetBasedController(model, [Level(CameraTask(), 0.0, 300.0), Level(JointTask(n_joints=8), 20.0, 15.0)],
                             [SetBasedTask(namespace["AltitudeTask"](), lower=2.0)], policy=RobustPolicy())
    out = ctl.compute(0.0, q, zeta, {"joints": TaskReference(position=c_shape)})
    assert out.active == ("altitude",) and out.sigma["altitude"] == pytest.approx(1.5)
    assert len(out.excluded_joints) == 1


def test_the_vehicle_howto_example_loads(tmp_path):
    import tomllib

    import uvms

    text = re.search(r"```toml\n(.*?)```", (ROOT / "docs/howto-new-vehicle.md").read_text(), re.S).group(1)
    tomllib.loads(text)  # valid TOML
    path = tmp_path / "my_snake.toml"
    path.write_text(text)
    model = uvms.load_vehicle(path)
    assert model.n_joints == 1 and model.n_thrusters == 1 and model.description.camera is not None
