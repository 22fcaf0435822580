"""Type stubs of fsp's extension module (re-exported by ``fsp``)."""

import os
from typing import Any, Dict, Iterable, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
CSV_COLUMNS: Tuple[str, ...]
EXPRESSION_NAMES: Tuple[str, ...]

PathLike = Union[str, "os.PathLike[str]"]
ArrayLike = npt.ArrayLike
Image = npt.NDArray[np.uint8]
"""An (H, W, 3) uint8 RGB image."""

class FspError(Exception): ...
class VideoError(FspError): ...
class LandmarksError(FspError): ...
class NoFaceError(LandmarksError): ...
class AdaptError(FspError): ...
class TrackingError(FspError): ...
class SubjectFileError(FspError): ...
class RenderError(FspError): ...
class OutputError(FspError): ...
class SynthError(FspError): ...
class ModelError(FspError): ...
class InputError(FspError): ...

class SpeechModel:
    """The linear speech model X(a) = mu + Phi a (mm; a in sigma units)."""

    @staticmethod
    def default() -> "SpeechModel": ...
    @staticmethod
    def load(path: PathLike) -> "SpeechModel": ...
    @property
    def id(self) -> str: ...
    @property
    def mode_names(self) -> List[str]: ...
    @property
    def sigma(self) -> npt.NDArray[np.float32]: ...
    @property
    def rest(self) -> npt.NDArray[np.float32]: ...
    @property
    def mean(self) -> npt.NDArray[np.float32]: ...
    @property
    def basis(self) -> npt.NDArray[np.float32]: ...
    @property
    def triangles(self) -> npt.NDArray[np.uint32]: ...
    @property
    def n_vertices(self) -> int: ...
    @property
    def n_modes(self) -> int: ...
    @property
    def landmark_schemes(self) -> List[str]: ...
    def shape(self, a: ArrayLike) -> npt.NDArray[np.float32]:
        """X(a): (n, 3) float32; ``a`` holds at most ``n_modes`` values (the rest are 0)."""
    def landmark_points(
        self, scheme: str, a: Optional[ArrayLike] = None
    ) -> npt.NDArray[np.float32]:
        """The landmarks of ``scheme`` on X(a): (k, 3) float32 mm, NaN where unregistered."""

class Subject:
    """The model adapted to one speaker, with its texture (the ``fsp adapt`` file)."""

    def save(self, path: PathLike) -> None: ...
    @staticmethod
    def load(path: PathLike, model: Optional[SpeechModel] = None) -> "Subject": ...
    @property
    def model(self) -> SpeechModel: ...
    @property
    def mean(self) -> npt.NDArray[np.float32]: ...
    @property
    def uv(self) -> npt.NDArray[np.float32]: ...
    @property
    def texture(self) -> Image: ...
    @property
    def rotation(self) -> npt.NDArray[np.float64]: ...
    @property
    def translation(self) -> npt.NDArray[np.float64]: ...
    @property
    def scale(self) -> float: ...
    @property
    def rms_px(self) -> float: ...
    @property
    def scheme(self) -> str: ...
    @property
    def model_id(self) -> str: ...
    @property
    def image_size(self) -> Tuple[int, int]: ...
    @property
    def camera(self) -> Dict[str, float]: ...
    @property
    def origin(self) -> Dict[str, Any]: ...

class Fit:
    """FSP and head pose fitted to landmarks."""

    @property
    def fsp(self) -> npt.NDArray[np.float64]: ...
    @property
    def rotation(self) -> npt.NDArray[np.float64]: ...
    @property
    def translation(self) -> npt.NDArray[np.float64]: ...
    @property
    def rms_px(self) -> float: ...
    @property
    def n_points(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def iterations(self) -> int: ...

class FrameResult:
    """The outcome of :meth:`Tracker.step`."""

    @property
    def fsp(self) -> npt.NDArray[np.float64]: ...
    @property
    def rotation(self) -> npt.NDArray[np.float64]: ...
    @property
    def translation(self) -> npt.NDArray[np.float64]: ...
    @property
    def cost(self) -> float: ...
    @property
    def iterations(self) -> int: ...
    @property
    def pixels(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def lost(self) -> bool: ...
    @property
    def low_confidence(self) -> bool: ...
    @property
    def mouth_outliers(self) -> float: ...
    @property
    def index(self) -> int: ...

class Track:
    """Per-frame results of :meth:`Tracker.track` (the rows of ``fsp track``'s CSV)."""

    def __len__(self) -> int: ...
    @property
    def frame(self) -> npt.NDArray[np.int64]: ...
    @property
    def time_s(self) -> npt.NDArray[np.float64]: ...
    @property
    def fsp(self) -> npt.NDArray[np.float64]: ...
    @property
    def expressions(self) -> npt.NDArray[np.float64]: ...
    @property
    def rotation(self) -> npt.NDArray[np.float64]: ...
    @property
    def translation(self) -> npt.NDArray[np.float64]: ...
    @property
    def cost(self) -> npt.NDArray[np.float64]: ...
    @property
    def converged(self) -> npt.NDArray[np.bool_]: ...
    @property
    def lost(self) -> npt.NDArray[np.bool_]: ...
    @property
    def low_confidence(self) -> npt.NDArray[np.bool_]: ...
    @property
    def mouth_outliers(self) -> npt.NDArray[np.float64]: ...
    @property
    def measures(self) -> npt.NDArray[np.float64]: ...
    @property
    def summary(self) -> Dict[str, Any]: ...
    @property
    def references(self) -> List[Dict[str, Any]]: ...
    def columns(self) -> Dict[str, npt.NDArray[Any]]: ...
    @staticmethod
    def load(path: PathLike) -> "Track": ...
    def landmarks(self, subject: Subject, scheme: str = "mediapipe468") -> npt.NDArray[np.float64]:
        """(n, k, 2) landmarks projected from the track; NaN on lost frames."""
    def to_csv(self, path: PathLike) -> None: ...
    def to_pandas(self) -> Any: ...

class Video:
    """A video file, folder of numbered images or image; iterating yields (H, W, 3) uint8."""

    def __init__(self, path: PathLike) -> None: ...
    @property
    def path(self) -> "os.PathLike[str]": ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def fps(self) -> float: ...
    @property
    def n_frames(self) -> Optional[int]: ...
    def frames(
        self, start: int = 0, end: Optional[int] = None, *, with_time: bool = False
    ) -> "FrameIter": ...
    def __iter__(self) -> "FrameIter": ...

class FrameIter:
    def __iter__(self) -> "FrameIter": ...
    def __next__(self) -> Any: ...

class Tracker:
    """The photometric tracker of one subject."""

    def __init__(
        self,
        subject: Subject,
        jacobian: str = "analytic",
        backend: str = "auto",
        *,
        levels: int = 2,
        iterations: int = 10,
        downscale: Optional[int] = None,
        fsp_prior: float = 0.002,
        prior_rest_frames: float = 25.0,
        lip_contact: float = 0.1,
        pose_prediction: float = 1.0,
        max_mouth_outliers: float = 0.4,
        landmark_weight: float = 30.0,
        expressions: bool | str | None = None,
        initial: Optional[Fit] = None,
        textures: str = "single",
    ) -> None: ...
    def track(
        self,
        frames: Union[PathLike, Video, Iterable[ArrayLike]],
        *,
        start: int = 0,
        end: Optional[int] = None,
        landmarks: Optional[PathLike] = None,
        fps: float = 25.0,
        redetect: bool = True,
    ) -> Track: ...
    def step(self, frame: ArrayLike) -> FrameResult: ...
    def reset(self, fit: Optional[Fit] = None) -> None: ...
    @property
    def backend(self) -> str: ...
    @property
    def options(self) -> Dict[str, Any]: ...

class Synth:
    """A synthetic talking-face sequence with its truth."""

    frames: npt.NDArray[np.uint8]
    time_s: npt.NDArray[np.float64]
    fsp: npt.NDArray[np.float64]
    rotation: npt.NDArray[np.float64]
    translation: npt.NDArray[np.float64]
    landmarks: npt.NDArray[np.float64]
    landmark_scheme: str
    fps: float
    motion_scale: float
    camera: Dict[str, float]
    def __len__(self) -> int: ...

def adapt(
    model: Optional[SpeechModel],
    image: Union[ArrayLike, PathLike],
    landmarks: Union[ArrayLike, PathLike, None] = None,
    scheme: Optional[str] = None,
    focal: Optional[float] = None,
    *,
    names: Optional[Sequence[str]] = None,
    frame: int = 0,
    face: int = 0,
) -> Subject: ...
def fit_landmarks(
    subject_or_model: Union[Subject, SpeechModel, None],
    landmarks: Union[ArrayLike, PathLike],
    scheme: Optional[str] = None,
    image_size: Optional[Tuple[int, int]] = None,
    focal: Optional[float] = None,
    *,
    names: Optional[Sequence[str]] = None,
    frame: int = 0,
) -> Fit: ...
def render(
    subject: Subject,
    fsp: Optional[ArrayLike] = None,
    rotation: Optional[ArrayLike] = None,
    translation: Optional[ArrayLike] = None,
    *,
    background: Optional[ArrayLike] = None,
    supersample: int = 1,
) -> Image: ...
def synth(
    frames: int = 60,
    width: int = 360,
    height: int = 288,
    *,
    fps: float = 25.0,
    noise: float = 2.0 / 255.0,
    seed: int = 1,
    lighting_change: bool = True,
    supersample: int = 3,
    face_fraction: float = 0.4,
    motion: float = 1.0,
    off_subspace: float = 1.0,
    head_motion: float = 1.0,
) -> Synth: ...
def main(args: Optional[Sequence[str]] = None) -> int: ...

def model_figure(out: PathLike, model: Optional[SpeechModel] = None) -> None:
    """``fsp model figure``: the paper's Fig. 1 (the four modes at ±3σ, frontal and turned) as a
    PNG."""

def plot(
    tracks: Sequence[PathLike],
    out: PathLike,
    alignments: Optional[Sequence[PathLike]] = None,
    *,
    tier: Optional[str] = None,
    any_words: bool = False,
    title: Optional[str] = None,
    width: int = 1200,
    height: int = 900,
) -> None:
    """``fsp plot``: the four FSP of result CSVs over time into ``out`` (.png or .svg), several
    tracks time-aligned on the words of ``alignments`` (one per track)."""
def render_video(
    track: PathLike,
    video: PathLike,
    out: PathLike,
    *,
    layout: Optional[Sequence[str]] = None,
    subject: Optional[PathLike] = None,
    crop: str = "face",
    supersample: int = 2,
    scale: Optional[int] = None,
) -> Tuple[int, int, int]:
    """``fsp render``: the tracked video side by side with the model (mp4); returns (frames,
    width, height)."""
def animate(
    track: PathLike,
    image: PathLike,
    out: PathLike,
    *,
    landmarks: Optional[PathLike] = None,
    audio: Optional[PathLike] = None,
    fps: Optional[float] = None,
    head_motion: bool = True,
    supersample: int = 2,
) -> Tuple[int, float, int, int]:
    """``fsp animate``: a still photo driven by a track (mp4); returns (frames, fps, width,
    height)."""

def landmarks(image: ArrayLike, face: int = 0, *, z: bool = False) -> npt.NDArray[np.float64]:
    """(468, 2) pixel landmarks (scheme mediapipe468) of face ``face`` (0 = largest), or
    (468, 3) with ``z=True``; raises NoFaceError."""
def detect_faces(image: ArrayLike) -> List[Dict[str, Any]]:
    """Faces, largest first: ``box`` (x0, y0, x1, y1), ``score``, ``keypoints`` (6, 2)."""

class Landmarker:
    """Landmarks through consecutive frames (detect once, then follow), like FaceMesh on video."""
    def __init__(self, face: int = 0, *, z: bool = False) -> None: ...
    def __call__(self, frame: ArrayLike) -> Optional[npt.NDArray[np.float64]]: ...
    def reset(self) -> None: ...
    @property
    def following(self) -> bool: ...

BatchItem = Tuple[str, Optional[str], Optional[str], str, bool]  # video, landmarks, subject, name, repose
def batch_manifest(manifest: PathLike, out: Optional[PathLike] = None,
                   overwrite: bool = False) -> List[BatchItem]: ...
def batch_items(videos: Sequence[PathLike], landmarks: Optional[Sequence[Optional[PathLike]]] = None,
                subjects: Optional[Sequence[Optional[PathLike]]] = None) -> List[BatchItem]: ...
def batch_track(video: PathLike, name: str, out: PathLike, landmarks: Optional[PathLike] = None,
                subject: Optional[PathLike] = None, backend: str = "auto",
                repose: bool = False) -> Dict[str, Any]: ...
def batch_earlier(video: PathLike, name: str, out: PathLike) -> Optional[Dict[str, Any]]: ...
def batch_write_summary(out: PathLike, rows: Sequence[Dict[str, Any]]) -> None: ...
