"""Type stubs of lasermix's Rust extension (python/src/); the package re-exports every name."""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

Points = npt.ArrayLike
"""An ``N × C`` array of points, C ≥ 3 (x, y, z, then intensity and any other column); float32
arrays are used as they are, others converted once (float64 points are computed in float32)."""
Labels = Optional[npt.ArrayLike]
"""One integer per point, of any integer dtype, or None. A mix's outputs keep the dtype; A's and
B's labels of different dtypes are both taken in numpy's ``result_type`` of the two (an error
where no integer dtype holds both), and a side without labels gives zeros of the other's dtype."""
Output = Tuple[np.ndarray, Optional[np.ndarray]]
"""One mixed scan: its points (``M × C`` float32, every column kept) and labels (or None)."""

class Error(Exception):
    """Any error of lasermix; its message names the file (or argument) and the problem."""

class InputError(Error, ValueError):
    """Input lasermix cannot use: a truncated or malformed file, a count mismatch, a NaN, an
    unknown label id, a bad argument. Also a ``ValueError``."""

class FileError(Error, OSError):
    """A file or folder that cannot be read or written. Also an ``OSError``."""

class Scan:
    """One scan of a :class:`Dataset`."""

    points: np.ndarray
    """``N × 4`` float32: x, y, z, intensity."""
    labels: Optional[np.ndarray]
    """uint32 raw label ids (semantic in the low 16 bits, instance above), or None."""
    ring: Optional[np.ndarray]
    """uint16 beam index of every point, or None."""
    id: str
    """The scan's id (``00/000000``, a nuScenes sample_data token, ``topic/index``)."""
    sensor: Optional[str]
    """The sensor preset's name (``os1-64``, …) or ``measured``; None where the dataset's own
    preset applies."""
    def __len__(self) -> int: ...
    # a Scan and a Dataset pickle (a DataLoader's workers return scans; ``spawn`` workers get the
    # dataset, opened again with the same options)

class Dataset:
    """A dataset opened by :func:`open`: ``len(ds)``, ``ds.ids``, ``ds[i]`` or ``ds["00/000000"]``
    (a nuScenes scan also by its sample token, as LaserMix's nuScenes split lists name it, or by
    its ``.pcd.bin`` name, bare or as ``samples/LIDAR_TOP/…``, as mmdet3d's infos do; a KITTI
    scan also by its ``sequences/SS/velodyne/FFFFFF.bin`` path): a key is read as a line of a
    split list is."""

    ids: List[str]
    """The scans' ids, in the dataset's order."""
    kind: str
    """``semantickitti``, ``scribblekitti``, ``nuscenes`` or ``mcap``."""
    root: str
    sensor: str
    """How the range image was chosen (``the semantickitti preset``, ``the sensor surveyed: …``)."""
    pitch: Tuple[float, float]
    """LaserMix's pitch range (up, down) in degrees, as ``mix`` takes it without ``--pitch``: the
    sensor's FOV where a sensor decided the image, else the dataset's preset (SemanticKITTI
    +3/−25°, nuScenes +10/−30°). ``lasermix(..., pitch=ds.pitch)`` gives the bytes ``mix`` writes."""
    range: Dict[str, Any]
    """The range image ``convert`` makes for this dataset, as :func:`range_image`'s keyword
    arguments (height, width, fov, rows, ring_order)."""
    problems: List[str]
    """Problems found while listing (scans left out, files without a partner, recordings damaged
    past their data section, which lose no scan)."""
    class_names: List[str]
    """The label map's class names; index 0 is ignore."""
    def __len__(self) -> int: ...
    def __getitem__(self, key: Union[int, str]) -> Scan: ...
    def classes(self, labels: npt.ArrayLike, *, indexing: str = "ignore0") -> np.ndarray:
        """The class indices (uint8) of raw label ids, as ``Scan.labels`` holds them, under the
        dataset's label map: 0 = ignore and 1..C, or with ``indexing="mmdet3d"`` 0..C − 1 and
        ignore = C. What :func:`voxelize`, :func:`polarmix` and :class:`Confusion` take. An id
        the map does not know is an :class:`InputError` naming it."""

def open(
    root: Union[str, PathLike],
    *,
    kind: Optional[str] = None,
    label_dir: Optional[str] = None,
    version: Optional[str] = None,
    topics: Optional[Sequence[str]] = None,
    label_config: Optional[Union[str, PathLike]] = None,
    drop_invalid: bool = False,
    follow_symlinks: bool = False,
    sensor: Optional[str] = None,
) -> Dataset:
    """Opens a SemanticKITTI or ScribbleKITTI root, a nuScenes dataroot, or an MCAP recording
    (a file or a folder). The options are the CLI's reader options (``--dataset``,
    ``--label-dir``, ``--version``, ``--topic``, ``--label-config``, ``--drop-invalid``,
    ``--follow-symlinks``, ``--sensor``: a preset's name, a sensor file or ``auto``). A folder
    whose scans are unfinished (a ``lasermix mix`` or ``synth`` writing there or stopped midway,
    or mix shards not yet merged) raises ``InputError``, as the CLI refuses it; so does ``Cache``."""

def range_image(
    points: Points,
    labels: Labels = None,
    *,
    height: Optional[int] = None,
    width: Optional[int] = None,
    fov: Optional[Tuple[float, float]] = None,
    rows: Optional[str] = None,
    ring: Optional[npt.ArrayLike] = None,
    ring_order: Optional[str] = None,
    preset: str = "semantickitti",
    ignore: int = 0,
) -> Dict[str, np.ndarray]:
    """The range image of a scan, as ``lasermix convert`` writes it and semantic-kitti-api's
    ``LaserScan`` computes it (arctan2 and arcsin correctly rounded).

    ``preset`` gives what is not given: a dataset's image (``semantickitti``: 64 × 2048,
    +3°/−25°; ``nuscenes``: 32 × 1920, +10°/−30°, rows by ring) or a sensor preset's
    (``os1-64``, ``vlp16``, ``pandar64``, …: one row per beam, as ``--sensor`` makes it).
    ``Dataset.range`` holds a dataset's own (``range_image(scan.points, ring=scan.ring,
    **ds.range)``); ``fov`` is (up, down) in degrees; ``rows`` is
    ``"inclination"`` or ``"ring"`` (then ``ring`` is needed, ``ring_order`` ``"bottom-first"`` or
    ``"top-first"``). Returns ``range`` (H × W float32), ``xyz`` (H × W × 3), ``remission``
    (H × W), ``mask`` (H × W bool, index ≥ 0; semantic-kitti-api's ``proj_mask`` is index > 0),
    ``index`` (H × W int32, the closest point, −1 where empty), ``point_pixel`` (N × 2 int32,
    row and column), and ``label`` (H × W, the labels' dtype, ``ignore`` where empty) when labels
    are given. Empty pixels hold −1. Returns at the origin (x = y = z = 0, a sensor's no-returns)
    are left out, as every command leaves them out: no pixel is theirs, and their
    ``point_pixel`` is (−1, −1)."""

def voxelize(
    points: Points,
    labels: Labels = None,
    *,
    grid: Optional[Tuple[int, int, int]] = None,
    min: Optional[Tuple[float, float, float]] = None,
    max: Optional[Tuple[float, float, float]] = None,
    vote_ignore: bool = False,
    preset: str = "semantickitti",
) -> Dict[str, np.ndarray]:
    """Cylindrical voxels as Cylinder3D computes them and ``convert`` writes them: ``point_cell``
    (N × 3 int32: rho, phi, z), ``cells`` (V × 3, the occupied cells sorted) and ``label`` (V
    uint8, each cell's majority class) when labels are given. Labels are class indices 0–255,
    0 = ignore (``Dataset.classes`` maps raw ids). ``vote_ignore`` is Cylinder3D's vote, where ignore wins its ties."""

def lasermix(
    points_a: Points,
    labels_a: Labels,
    points_b: Points,
    labels_b: Labels,
    *,
    areas: Union[int, Sequence[int], None] = None,
    pitch: Tuple[float, float] = (3.0, -25.0),
    seed: Optional[int] = None,
    pair: int = 0,
) -> Tuple[Output, Output]:
    """LaserMix of A and B: output 1 takes the even inclination areas (0 at the top) from A and
    the odd ones from B, output 2 the rest, as mmdet3d's transform and ``lasermix mix`` do.
    ``areas``: an int fixes the number of areas (1 to 64, as ``mix --areas``), a sequence is drawn from (default 3, 4, 5, 6);
    ``pitch`` is (up, down) in degrees. With ``seed``, the draw is ``lasermix mix --seed``'s for
    pair ``pair``; None draws a fresh seed."""

def polarmix(
    points_a: Points,
    labels_a: Labels,
    points_b: Points,
    labels_b: Labels,
    *,
    instance_classes: Optional[Sequence[int]] = None,
    swap_ratio: float = 0.5,
    rotate_paste_ratio: float = 1.0,
    seed: Optional[int] = None,
    pair: int = 0,
) -> Tuple[Output, Output]:
    """PolarMix as mmdet3d's transform computes it: output 1 is A with B's half plane swapped in
    and B's points of ``instance_classes`` pasted three times, output 2 the same of B with A,
    drawing after output 1. The labels are compared with ``instance_classes`` as class indices
    (0–255; default SemanticKITTI's vehicles and humans, 1–8): pass class indices
    (``Dataset.classes(scan.labels)``), not raw ids, whose instance bits match no class."""

def polarmix_one(
    points: Points,
    labels: Labels,
    mix_points: Points,
    mix_labels: Labels,
    *,
    instance_classes: Sequence[int],
    swap_ratio: float = 0.5,
    rotate_paste_ratio: float = 1.0,
    random: Callable[[], float],
) -> Output:
    """One PolarMix output, its uniform draws taken from ``random()`` in mmdet3d's order (the
    core of :class:`lasermix.mmdet3d.PolarMix`)."""

def cutmix(
    points_a: Points,
    labels_a: Labels,
    points_b: Points,
    labels_b: Labels,
    *,
    height: Optional[int] = None,
    width: Optional[int] = None,
    fov: Optional[Tuple[float, float]] = None,
    rows: Optional[str] = None,
    ring_order: Optional[str] = None,
    ring_a: Optional[npt.ArrayLike] = None,
    ring_b: Optional[npt.ArrayLike] = None,
    preset: str = "semantickitti",
    seed: Optional[int] = None,
    pair: int = 0,
) -> Tuple[Output, Output]:
    """CutMix: output 1 is A outside a random range-view box, then B inside it; output 2 the
    other way round. The range view is as :func:`range_image`'s (``preset``, ``height``,
    ``width``, ``fov``, ``rows``, ``ring_order``); rows by ring (``preset="nuscenes"``) need
    ``ring_a`` and ``ring_b``, as ``mix`` uses the rings."""

def cutout(
    points_a: Points,
    labels_a: Labels,
    points_b: Points,
    labels_b: Labels,
    *,
    height: Optional[int] = None,
    width: Optional[int] = None,
    fov: Optional[Tuple[float, float]] = None,
    rows: Optional[str] = None,
    ring_order: Optional[str] = None,
    ring_a: Optional[npt.ArrayLike] = None,
    ring_b: Optional[npt.ArrayLike] = None,
    preset: str = "semantickitti",
    seed: Optional[int] = None,
    pair: int = 0,
) -> Tuple[Output, Output]:
    """Cutout: the same random range-view box emptied in A (output 1) and in B (output 2); the
    range view as :func:`cutmix`'s."""

def mixup(
    points_a: Points,
    labels_a: Labels,
    points_b: Points,
    labels_b: Labels,
    *,
    seed: Optional[int] = None,
    pair: int = 0,
) -> Tuple[Output, Output]:
    """Mixup as a random point partition: every point of A, then of B, goes to output 1 or 2
    with p = 0.5."""

def mix3d(
    points_a: Points, labels_a: Labels, points_b: Points, labels_b: Labels
) -> Tuple[Output, Output]:
    """Mix3D: the union of A and B (output 1: A then B; output 2: B then A)."""

class Cache:
    """A cache written by ``lasermix convert``: ``len(cache)``, ``cache.ids``, ``cache[i]`` or
    ``cache["00/000000"]`` (a nuScenes scan also by its sample token or ``.pcd.bin`` name) → a dict of read-only numpy
    arrays mapped from its files (no copy: ``range`` 5 × H × W float32, ``range_index``,
    ``point_pixel``, ``range_label``, ``point_label``, ``voxel_coord``, ``voxel_cells``,
    ``voxel_label``, those present) with
    ``id`` and ``meta`` (the manifest's entry). A map-style ``torch.utils.data.Dataset`` as it is,
    and it pickles (a ``spawn`` worker opens it again).

    The arrays map the files, as ``np.load(path, mmap_mode="r")`` does: a file rewritten in place
    and cut short while an array of it is in use ends the process (SIGBUS). ``convert`` never
    does that (it replaces files by rename); other tools writing into a cache in use must not."""

    problems: List[str]
    """What the cache lacks: each scan that failed when it was written, and each source file
    read in part or not at all (a damaged recording), whose lost scans have no id."""
    ids: List[str]
    params: Dict[str, Any]
    """The parameters the cache was made with (the manifest's ``params``)."""
    ignore_index: int
    """The class index of ignore (and of empty pixels) in the label arrays."""
    root: str
    def __init__(self, path: Union[str, PathLike]) -> None: ...
    def __len__(self) -> int: ...
    def __getitem__(self, key: Union[int, str]) -> Dict[str, Any]: ...

class Confusion:
    """A confusion matrix under a benchmark's protocol: ``semantickitti`` (semantic-kitti-api's
    ``iouEval``), ``nuscenes`` (the devkit's lidarseg ``ConfusionMatrix``) or ``mmdet3d``
    (``seg_eval``). ``classes`` is their number or their names (default: the protocol's dataset).
    Indices are 0 = ignore and 1..C where ``ignore_index`` is 0 (the default of
    ``semantickitti`` and ``nuscenes``), else 0..C − 1 with ignore = ``ignore_index`` (at least
    C; the default of ``mmdet3d`` is C). Threads may share a matrix; it pickles, and matrices from
    workers or ranks add up."""

    counts: np.ndarray
    """(C + 1) × (C + 1) uint64, ground truth × prediction, 0 = ignore."""
    protocol: str
    classes: List[str]
    def __init__(
        self,
        protocol: str = "semantickitti",
        classes: Union[int, Sequence[str], None] = None,
        *,
        ignore_index: Optional[int] = None,
    ) -> None: ...
    def add(self, pred: npt.ArrayLike, gt: npt.ArrayLike) -> None:
        """Adds predictions and ground truth of the same number of points (any shape or integer
        dtype)."""
    def merge(self, other: "Confusion") -> None:
        """Adds another matrix of the same protocol and classes (from a worker or a rank)."""
    def __add__(self, other: "Confusion") -> "Confusion": ...
    def __iadd__(self, other: "Confusion") -> "Confusion": ...
    def result(self) -> Dict[str, Any]:
        """The object ``lasermix eval --json`` prints: ``protocol``, ``scans`` (batches added),
        ``points``, ``scored_points``, ``classes``, ``iou`` (None where the protocol gives NaN),
        ``miou``, ``accuracy``, ``confusion`` (the protocol's own matrix), and ``fw_iou``
        (nuscenes) or ``class_accuracy`` (mmdet3d). Under ``semantickitti`` a class absent from
        both counts 0 in the mean, as ``iouEval`` does."""

def mix_range_images(
    a: Dict[str, Any],
    b: Dict[str, Any],
    *,
    strategy: str = "lasermix",
    areas: Union[int, Sequence[int], None] = None,
    azimuth_areas: Optional[int] = None,
    seed: Optional[int] = None,
    pair: int = 0,
    ignore: int = 0,
) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """The range-view mixes of cached images (dicts with ``range``, 5 × H × W float32, and
    optionally ``range_label``, H × W uint8, as :class:`Cache` items are), as ``lasermix mix
    --cache`` makes them: ``lasermix`` (A's even row bands and B's odd ones), ``lasermix-grid``
    (bands × ``azimuth_areas`` column sectors, a checkerboard), ``cutmix`` (a box of half the
    height and width from B) and ``cutout`` (that box emptied). Each output is the scan folder
    ``mix --cache`` writes: ``range``, ``range_label``, and the point arrays of its filled pixels
    (``range_index``, ``point_pixel``, ``point_label``), plus ``draw`` (the number of bands and
    their edges, or the box). ``ignore`` fills the labels of an image without them (the cache's
    ``ignore_index``). ``areas`` applies to the two LaserMix strategies and ``azimuth_areas``
    (default 2, at most the image's columns) to ``lasermix-grid`` only: given to another strategy,
    either is refused (``ValueError``), as the command line refuses an option it would ignore."""
