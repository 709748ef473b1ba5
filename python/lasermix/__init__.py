"""lasermix for Python: LiDAR segmentation data for semi-supervised training, from Rust.

Open a dataset and read its scans (:func:`open`), project them as semantic-kitti-api does
(:func:`range_image`) and voxelise them as Cylinder3D does (:func:`voxelize`), mix a labeled and
an unlabeled scan online (:func:`lasermix`, and the baselines :func:`polarmix`, :func:`cutmix`,
:func:`cutout`, :func:`mixup`, :func:`mix3d`; on cached range images :func:`mix_range_images`),
read convert's cache without copying (:class:`Cache`), and score predictions as the benchmarks do (:class:`Confusion`).
:mod:`lasermix.mmdet3d` has mmdet3d's ``LaserMix`` and ``PolarMix`` transforms on the same core.

Every function releases the GIL while it works; the package is safe in forked DataLoader
workers. Errors are :class:`Error` (:class:`InputError`, :class:`FileError`), with the library's
messages. Every name is documented in its docstring and in the type stubs (``_native.pyi``).
"""

from ._native import (
    Cache,
    Confusion,
    Dataset,
    Error,
    FileError,
    InputError,
    Scan,
    __version__,
    cutmix,
    cutout,
    lasermix,
    mix3d,
    mix_range_images,
    mixup,
    open,
    polarmix,
    polarmix_one,
    range_image,
    voxelize,
)

__all__ = [
    "Cache",
    "Confusion",
    "Dataset",
    "Error",
    "FileError",
    "InputError",
    "Scan",
    "__version__",
    "cutmix",
    "cutout",
    "lasermix",
    "mix3d",
    "mix_range_images",
    "mixup",
    "open",
    "polarmix",
    "polarmix_one",
    "range_image",
    "voxelize",
]


def _restore_confusion(protocol, names, ignore_index, counts, scans, points):
    """Rebuilds a pickled :class:`Confusion` (its ``__reduce__``)."""
    return Confusion._from_state(protocol, names, ignore_index, counts, scans, points)


def _restore_scan(points, labels, ring, id, sensor):
    """Rebuilds a pickled :class:`Scan` (its ``__reduce__``)."""
    return Scan._from(points, labels, ring, id, sensor)
