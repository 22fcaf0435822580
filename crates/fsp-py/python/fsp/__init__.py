"""fsp: Facial Speech Parameters from video (Reveret & Essa 2001).

A 3-D linear face model with four speech parameters (jaw opening, lip rounding, lip closure,
lip raising), adapted to a speaker from landmarks and tracked through a video by
analysis-by-synthesis. Arrays in and out are numpy arrays; images are (H, W, 3) uint8 RGB.

>>> import fsp
>>> s = fsp.synth(frames=5)                              # a synthetic talking face
>>> subject = fsp.adapt(None, s.frames[0], s.landmarks)  # the model fitted to it
>>> track = fsp.Tracker(subject).track(s.frames)         # FSP + head pose per frame
>>> track.fsp.shape
(5, 4)

On real video, fsp finds the face and its landmarks itself (``fsp.landmarks``,
``fsp.Landmarker``): ``fsp.adapt(None, "clip.mp4")`` then ``fsp.Tracker(subject).track("clip.mp4")``.

The ``fsp`` command installed with the package is the Rust CLI (``fsp --help``).
"""

import os as _os

# Mesa's device-select Vulkan layer prints "error: XDG_RUNTIME_DIR is invalid ..." on headless
# machines while ordering GPUs; fsp picks its adapter itself (WGPU_BACKEND, WGPU_ADAPTER_NAME).
_os.environ.setdefault("NODEVICE_SELECT", "1")

from ._fsp import (  # noqa: E402
    CSV_COLUMNS,
    EXPRESSION_NAMES,
    AdaptError,
    Fit,
    FrameIter,
    FrameResult,
    FspError,
    InputError,
    Landmarker,
    LandmarksError,
    ModelError,
    NoFaceError,
    OutputError,
    RenderError,
    SpeechModel,
    Subject,
    SubjectFileError,
    Synth,
    SynthError,
    Track,
    Tracker,
    TrackingError,
    Video,
    VideoError,
    __version__,
    adapt,
    animate,
    detect_faces,
    fit_landmarks,
    landmarks,
    main,
    model_figure,
    plot,
    render,
    render_video,
    synth,
)

__all__ = [
    "CSV_COLUMNS",
    "EXPRESSION_NAMES",
    "AdaptError",
    "Fit",
    "FrameIter",
    "FrameResult",
    "FspError",
    "InputError",
    "Landmarker",
    "LandmarksError",
    "ModelError",
    "NoFaceError",
    "OutputError",
    "RenderError",
    "SpeechModel",
    "Subject",
    "SubjectFileError",
    "Synth",
    "SynthError",
    "Track",
    "Tracker",
    "TrackingError",
    "Video",
    "VideoError",
    "__version__",
    "adapt",
    "animate",
    "detect_faces",
    "fit_landmarks",
    "landmarks",
    "main",
    "model_figure",
    "plot",
    "render",
    "render_video",
    "synth",
]
