"""The :class:`Viewer` widget: a ``jupyter_rfb.RemoteFrameBuffer`` that ray-casts every frame.

It needs the ``viewer`` extra (``pip install nurbsray[viewer]``:
jupyter_rfb, which brings anywidget and ipywidgets).
"""

from __future__ import annotations

import base64
import html
import time
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

try:
    import ipywidgets  # type: ignore[import-untyped]
    from jupyter_rfb import RemoteFrameBuffer  # type: ignore[import-untyped]
except ImportError as _e:  # pragma: no cover - the extra is installed wherever the viewer is tested
    raise ImportError(f"nurbsray.viewer needs jupyter_rfb: pip install nurbsray[viewer] ({_e})") from _e

from .._args import as_int
from ..camera import MAX_PIXELS, Camera
from ..render import METHODS, render
from ..result import RenderResult, Status
from ..scene import Scene
from ..shade import png_bytes, shade
from ..surface import Surface
from .controls import OrbitControls

__all__ = ["Viewer", "VIEWER_MODES", "KEYS", "FAILURE_STATUSES"]

#: Shading modes of the viewer (its toolbar, in this order), all modes of :func:`nurbsray.shade`.
VIEWER_MODES: Tuple[str, ...] = ("lambert", "normal", "surface", "iterations", "status")
#: Keys (``key_down`` events) and what they do: a digit picks a shading
#: mode, ``m`` the next mode, ``r`` resets the view.
KEYS: Dict[str, str] = {
    "1": "lambert",
    "2": "normal",
    "3": "surface",
    "4": "iterations",
    "5": "status",
    "m": "next mode",
    "r": "reset view",
}
#: Statuses the text line counts as not converged (a ray whose Newton solve
#: failed, rather than one that misses every surface, or hits one behind the
#: eye or beyond the far limit).
FAILURE_STATUSES: Tuple[Status, ...] = (Status.DIVERGED, Status.LEFT_DOMAIN, Status.MAX_ITER, Status.UNRESOLVED)
#: The outputs each mode renders (a frame needs no more; the picture is the
#: one ``shade`` makes of a render with the default outputs).
_MODE_OUTPUTS: Dict[str, Tuple[str, ...]] = {
    "lambert": ("surface", "normal", "status"),
    "normal": ("normal", "status"),
    "surface": ("surface", "status"),
    "iterations": ("iterations", "status"),
    "status": ("normal", "status"),
}
#: Largest ``drag_scale``.
MAX_DRAG_SCALE = 16


def _as_scene(scene: object) -> Scene:
    if isinstance(scene, Scene):
        sc = scene
    elif isinstance(scene, Surface):
        sc = Scene([scene])
    elif isinstance(scene, (list, tuple)):
        for k, s in enumerate(scene):
            if not isinstance(s, Surface):
                raise TypeError(f"scene: item {k} is not a Surface ({type(s).__name__})")
        sc = Scene(scene)
    else:
        raise TypeError(f"scene: expected a Scene, a Surface or a list of Surfaces, got {type(scene).__name__}")
    if len(sc) == 0:
        raise ValueError("scene: is empty; the viewer needs at least one surface")
    return sc


def _mode(mode: object) -> str:
    if not isinstance(mode, str):
        raise TypeError(f"mode: expected a string, got {mode!r}")
    if mode not in VIEWER_MODES:
        raise ValueError(f"mode: must be one of {VIEWER_MODES}, got {mode!r}")
    return mode


def _upscale(img: np.ndarray, s: int, h: int, w: int) -> np.ndarray:
    """``img`` with every pixel repeated ``s`` x ``s`` times, cut or edge-padded to (h, w)."""
    big = np.repeat(np.repeat(img, s, axis=0), s, axis=1)[:h, :w]
    ph, pw = h - big.shape[0], w - big.shape[1]
    if ph or pw:
        big = np.pad(big, ((0, ph), (0, pw), (0, 0)), mode="edge")
    return np.ascontiguousarray(big)


def _away_from_silhouettes(status: np.ndarray, radius: int) -> int:
    """Failed pixels (:data:`FAILURE_STATUSES`) farther than ``radius`` pixels (Chebyshev) from every
    ``NO_SEED`` pixel.

    A pixel next to the prior map's outline borrows its neighbours' starts
    (the map's tessellation may be off by a fraction of a pixel); where its
    ray passes beside the surface, those Newton solves fail and the ray
    misses: a failure status on the right answer. A failure away from every
    background pixel is a hole in the surface.
    """
    fail = np.isin(status, np.array([int(s) for s in FAILURE_STATUSES], dtype=status.dtype))
    if not fail.any():
        return 0
    near = status == Status.NO_SEED
    h, w = near.shape
    for _ in range(radius):  # grow by one pixel (3 x 3 neighbourhood) per step
        p = np.pad(near, 1)
        near = np.zeros_like(near)
        for di in range(3):
            for dj in range(3):
                near |= p[di:di + h, dj:dj + w]
    return int((fail & ~near).sum())


def _xy(event: Mapping[str, Any]) -> Optional[Tuple[float, float]]:
    x, y = event.get("x"), event.get("y")
    if x is None or y is None:
        return None
    return float(x), float(y)


class Viewer(RemoteFrameBuffer):  # type: ignore[misc]  # jupyter_rfb has no type information (subclassing Any)
    """An exact NURBS viewer in a notebook: every frame is a nurbsray render.

    A ``jupyter_rfb.RemoteFrameBuffer`` widget: show it as the last
    expression of a cell (it comes with a toolbar above the picture and a
    text line below it). Drag to orbit about the scene centre, shift-drag
    (or drag with the right or middle button) to pan, use the wheel to zoom;
    the toolbar, or the keys of :data:`KEYS`, switch the shading between
    lambert, normal, surface, iterations and status (failures in colour,
    see :data:`nurbsray.shade.STATUS_COLORS`). The text line gives the
    milliseconds per frame (render and shading), the hits and the pixels
    that did not converge (:data:`FAILURE_STATUSES`, by status).

    Parameters
    ----------
    scene : Scene, Surface or sequence of Surface
        What to show (at least one surface).
    width, height : int
        Frame size in pixels (also the widget's size on the page).
    method : {"prior-map", "prior-map-rgb8", "martin", "bezier-clip"}
        The renderer (see :func:`nurbsray.render`).
    mode : str
        Initial shading mode, one of :data:`VIEWER_MODES`.
    drag_scale : int
        While the pointer drags, frames are rendered at ``1 / drag_scale``
        of the size in each direction and shown enlarged (1 = always full
        size), in [1, 16].

    Attributes
    ----------
    controls : OrbitControls
        The view (orbit, pan and zoom state).
    toolbar : ipywidgets.ToggleButtons
        The shading modes.
    status_line : ipywidgets.Label
        The text line under the picture (:attr:`info`).
    panel : ipywidgets.VBox
        Toolbar, picture and text line: what the notebook shows.
    last_result : RenderResult or None
        The render of the last frame.

    Raises
    ------
    TypeError, ValueError
        For a bad argument (the message names it).

    Notes
    -----
    :meth:`get_frame` renders at full size, except while a drag is under
    way, so the frame after a ``pointer_up`` or a ``wheel`` event is
    ``shade(render(viewer.scene, viewer.camera, method=viewer.method),
    viewer.mode)``, bit for bit. :attr:`camera` is the current view as a
    :class:`nurbsray.Camera`, to render at any size or to hand to Mitsuba.
    """

    def __init__(
        self,
        scene: object,
        width: int = 640,
        height: int = 480,
        method: str = "prior-map",
        *,
        mode: str = "lambert",
        drag_scale: int = 2,
    ) -> None:
        sc = _as_scene(scene)
        w = as_int(width, "width", minimum=1)
        h = as_int(height, "height", minimum=1)
        if w * h > MAX_PIXELS:
            raise ValueError(f"width: a frame of {w} x {h} pixels exceeds the limit of {MAX_PIXELS} pixels")
        if not isinstance(method, str):
            raise TypeError(f"method: expected a string, got {method!r}")
        if method not in METHODS:
            raise ValueError(f"method: must be one of {METHODS}, got {method!r}")
        m = _mode(mode)
        ds = as_int(drag_scale, "drag_scale", minimum=1, maximum=MAX_DRAG_SCALE)
        controls = OrbitControls(sc.default_camera(w, h))
        super().__init__(css_width=f"{w}px", css_height=f"{h}px", resizable=False)
        self._scene, self._width, self._height, self._method = sc, w, h, method
        self._mode_name, self.drag_scale = m, ds
        self.controls = controls
        self._drag: Optional[Dict[str, Any]] = None
        self._full_next = False  # the frame after a wheel event is full size, even during a drag
        self._view_size = (float(w), float(h))
        self._info = ""
        self.last_result: Optional[RenderResult] = None
        self._last_frame: Optional[np.ndarray] = None
        self.toolbar = ipywidgets.ToggleButtons(options=list(VIEWER_MODES), value=m, tooltips=[
            f"key {k}" for k in "12345"])
        self.toolbar.observe(self._on_toolbar, names="value")
        self.status_line = ipywidgets.Label(value="")
        self.panel = ipywidgets.VBox([self.toolbar, self, self.status_line])

    # ------------------------------------------------------------------ properties
    @property
    def scene(self) -> Scene:
        """The scene shown."""
        return self._scene

    @property
    def width(self) -> int:
        """Frame width in pixels."""
        return self._width

    @property
    def height(self) -> int:
        """Frame height in pixels."""
        return self._height

    @property
    def method(self) -> str:
        """The renderer (a method of :func:`nurbsray.render`)."""
        return self._method

    @property
    def camera(self) -> Camera:
        """The current view as a full-size :class:`nurbsray.Camera` (``width`` x ``height``)."""
        return self.controls.camera(self._width, self._height)

    @property
    def mode(self) -> str:
        """The shading mode (one of :data:`VIEWER_MODES`); setting it redraws."""
        return self._mode_name

    @mode.setter
    def mode(self, value: str) -> None:
        m = _mode(value)
        if m != self._mode_name:
            self._mode_name = m
            if self.toolbar.value != m:
                self.toolbar.value = m
            self.request_draw()

    @property
    def info(self) -> str:
        """The text line of the last frame: ms per frame, hits and non-converged pixels."""
        return self._info

    @property
    def dragging(self) -> bool:
        """True between a ``pointer_down`` and its ``pointer_up``."""
        return self._drag is not None

    def _on_toolbar(self, change: Mapping[str, Any]) -> None:
        self.mode = change["new"]

    # ------------------------------------------------------------------ events
    def handle_event(self, event: Mapping[str, Any]) -> None:
        """Handle one event of the jupyter_rfb event spec.

        Parameters
        ----------
        event : dict
            With ``type`` (or the older ``event_type``): ``pointer_down``,
            ``pointer_move``, ``pointer_up`` (``x``, ``y`` in logical
            pixels, ``button``, ``buttons``, ``modifiers``), ``wheel``
            (``dy``), ``key_down`` (``key``) or ``resize`` (``width``,
            ``height``); other events are ignored.

        Notes
        -----
        A drag with button 1 orbits (:meth:`OrbitControls.orbit`), with
        Shift held or with another button it pans
        (:meth:`OrbitControls.pan`); a wheel event zooms
        (:meth:`OrbitControls.zoom`). Every change requests a frame.
        """
        if not isinstance(event, Mapping):
            raise TypeError(f"event: expected a dict, got {type(event).__name__}")
        kind = event.get("type", event.get("event_type"))
        if kind == "resize":
            w, h = event.get("width"), event.get("height")
            if w and h and w > 0 and h > 0:
                self._view_size = (float(w), float(h))
        elif kind == "pointer_down":
            xy = _xy(event)
            if xy is not None:
                self._drag = {"x": xy[0], "y": xy[1], "button": event.get("button", 1),
                              "modifiers": tuple(event.get("modifiers", ())), "moved": False}
        elif kind in ("pointer_move", "pointer_up"):
            if self._drag is not None:
                xy = _xy(event)
                if xy is not None:
                    self._move(event, xy)
                if kind == "pointer_up":
                    self._drag = None
                    self.request_draw()
        elif kind == "wheel":
            self.controls.zoom(float(event.get("dy", 0.0) or 0.0))
            self._full_next = True
            self.request_draw()
        elif kind == "key_down":
            key = str(event.get("key", ""))
            action = KEYS.get(key.lower() if len(key) == 1 else key)
            if action in VIEWER_MODES:
                self.mode = action
            elif action == "next mode":
                self.mode = VIEWER_MODES[(VIEWER_MODES.index(self._mode_name) + 1) % len(VIEWER_MODES)]
            elif action == "reset view":
                self.controls.reset()
                self.request_draw()

    def _move(self, event: Mapping[str, Any], xy: Tuple[float, float]) -> None:
        d = self._drag
        assert d is not None
        dx, dy = xy[0] - d["x"], xy[1] - d["y"]
        d["x"], d["y"] = xy
        if dx == 0.0 and dy == 0.0:
            return
        mods = tuple(event.get("modifiers", d["modifiers"]))
        vw, vh = self._view_size
        if "Shift" in mods or d["button"] not in (0, 1):
            self.controls.pan(dx, dy, vh)
        else:
            self.controls.orbit(dx, dy, vw, vh)
        d["moved"] = True
        self.request_draw()

    # ------------------------------------------------------------------ frames
    def get_frame(self) -> np.ndarray:
        """Render the next frame.

        Returns
        -------
        numpy.ndarray
            (height, width, 3) uint8: ``shade(render(scene, camera,
            method=method), mode)``; while a drag is under way (after its
            first move, except for the frame after a ``wheel`` event), the
            same at ``1 / drag_scale`` of the size, each pixel repeated
            ``drag_scale`` x ``drag_scale`` times.
        """
        preview = self._drag is not None and self._drag["moved"] and self.drag_scale > 1 and not self._full_next
        self._full_next = False
        w, h = self._width, self._height
        s = self.drag_scale if preview else 1
        cam = self.controls.camera(max(1, w // s), max(1, h // s)) if preview else self.camera
        t0 = time.perf_counter()
        res = render(self._scene, cam, method=self._method, outputs=_MODE_OUTPUTS[self._mode_name])
        img = shade(res, self._mode_name)
        ms = 1e3 * (time.perf_counter() - t0)
        if preview:
            img = _upscale(img, s, h, w)
        self.last_result = res
        self._last_frame = img
        self._info = self._line(res, ms, cam, preview)
        self.status_line.value = self._info
        return img

    def _line(self, res: RenderResult, ms: float, cam: Camera, preview: bool) -> str:
        st = res.stats
        counts = st["status_counts"]
        fails = [(s.name.lower(), int(counts.get(s.name.lower(), 0))) for s in FAILURE_STATUSES]
        n_fail = sum(n for _, n in fails)
        line = (f"{ms:.0f} ms/frame ({cam.width}x{cam.height}{', drag preview' if preview else ''}, "
                f"{self._method}, {self._mode_name}): {st['hits']:,} hits of {st['rays']:,} pixels; "
                f"{n_fail:,} not converged")
        if n_fail:
            inside = _away_from_silhouettes(res.status, int(st.get("margin_px") or 2) + 1)
            line += (" (" + ", ".join(f"{name} {n:,}" for name, n in fails if n)
                     + f"): {n_fail - inside:,} at the silhouette, {inside:,} inside")
        return line

    # ------------------------------------------------------------------ display
    def _repr_mimebundle_(self, **kwargs: Any) -> Any:
        """The panel (toolbar, picture, text line), with a static picture for viewers without widgets."""
        bundle = self.panel._repr_mimebundle_(**kwargs)
        data = bundle[0] if isinstance(bundle, tuple) else bundle
        if isinstance(data, dict):
            frame = self._last_frame if self._last_frame is not None else self.get_frame()
            b64 = base64.b64encode(png_bytes(frame)).decode("ascii")
            data["text/html"] = (f'<img src="data:image/png;base64,{b64}" width="{self._width}" '
                                 f'height="{self._height}" alt="nurbsray viewer"/><br/>'
                                 f"<code>{html.escape(self._info)}</code>")
        return bundle

    def __repr__(self) -> str:
        return (f"Viewer({self._scene!r}, {self._width}x{self._height}, method={self._method!r}, "
                f"mode={self._mode_name!r})")

    def close(self, *args: Any, **kwargs: Any) -> None:
        """Close the widget, its toolbar, text line and panel."""
        if "_output_context" not in self.__dict__:  # __init__ refused its arguments: nothing was opened
            return
        for name in ("toolbar", "status_line", "panel"):  # absent if __init__ refused its arguments
            w = self.__dict__.get(name)
            if w is not None:
                w.close()
        super().close(*args, **kwargs)

