"""OpenCV, imported on first use: ``import uvms`` works without it; the rendered camera needs the ``vision``
extra.

    pip install "uvms[vision]"        (installs opencv-python-headless)
"""

from __future__ import annotations

from types import ModuleType

INSTALL_HINT = 'pip install "uvms[vision]" (it installs opencv-python-headless)'


def require_cv2() -> ModuleType:
    """The ``cv2`` module; an ImportError naming the ``vision`` extra when OpenCV is not installed."""
    try:
        import cv2
    except ImportError as exc:
        raise ImportError(
            f"the rendered camera (uvms.vision: board, render, detect) needs OpenCV, which is not installed: "
            f"{INSTALL_HINT}"
        ) from exc
    if not hasattr(cv2, "aruco"):
        raise ImportError(
            f"the installed OpenCV {getattr(cv2, '__version__', '?')} has no cv2.aruco module (OpenCV ≥ 4.7 "
            f"with the aruco module is needed): {INSTALL_HINT}"
        )
    return cv2
