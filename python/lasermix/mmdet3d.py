"""mmdet3d's ``LaserMix`` and ``PolarMix`` transforms, on lasermix's core.

Each class takes mmdet3d's constructor arguments and keeps its results-dict contract
(``points``: a ``BasePoints`` or an ``N × C`` array, ``pts_semantic_mask``, ``dataset`` with
``get_data_info`` and ``len``), and draws from ``np.random`` exactly as mmdet3d's own transform
does, in the same order: given the same random state, the output equals mmdet3d's point for point
(python/tests/test_mmdet3d.py runs mmdet3d 1.4.0's code beside it). The mixing itself is
lasermix's (:func:`lasermix.lasermix`, PolarMix's core), in Rust, without the GIL.

When mmdet3d is importable the transforms are registered in its ``TRANSFORMS`` registry as
``LasermixLaserMix`` and ``LasermixPolarMix`` (mmdet3d's own ``LaserMix`` and ``PolarMix`` keep
their names): ``dict(type="LasermixLaserMix", num_areas=[3, 4, 5, 6], pitch_angles=[-25, 3],
pre_transform=[...])`` in a config, after ``import lasermix.mmdet3d`` (``custom_imports``).
"""

from __future__ import annotations

from typing import Any, Callable, List, Optional, Sequence

import numpy as np

from . import _native

try:  # mmcv's base class and Compose, where mmcv is installed
    from mmcv.transforms import BaseTransform, Compose
except Exception:  # pragma: no cover - exercised where mmcv is absent

    class BaseTransform:  # type: ignore[no-redef]
        """mmcv's ``BaseTransform`` contract: calling the transform runs ``transform``."""

        def __call__(self, results: dict) -> Optional[dict]:
            return self.transform(results)

        def transform(self, results: dict) -> Optional[dict]:
            raise NotImplementedError

    class Compose:  # type: ignore[no-redef]
        """mmcv's ``Compose`` for transforms given as callables (configs need mmcv)."""

        def __init__(self, transforms: Sequence[Any]) -> None:
            self.transforms = []
            for t in transforms:
                if not callable(t):
                    raise TypeError(
                        f"pre_transform: {t!r} is not callable; transforms given as configs "
                        "need mmcv installed"
                    )
                self.transforms.append(t)

        def __call__(self, results: dict) -> Optional[dict]:
            for t in self.transforms:
                results = t(results)
                if results is None:
                    return None
            return results


__all__ = ["LaserMix", "PolarMix"]


def _as_array(points: Any) -> "tuple[np.ndarray, Callable[[np.ndarray], Any]]":
    """The ``N × C`` float32 rows of ``points`` and how to make an output of the same kind."""
    if isinstance(points, np.ndarray):
        return points, lambda rows: rows
    tensor = getattr(points, "tensor", None)
    if tensor is None:
        raise TypeError(
            f"points: a BasePoints or an N x C array, not {type(points).__name__}"
        )
    array = tensor.numpy() if hasattr(tensor, "numpy") else np.asarray(tensor)
    return array, points.new_point


def _mixed_rows(mix: Callable[..., Any], rows: np.ndarray, mix_rows: np.ndarray, *args, **kwargs):
    """`mix(rows, ..., mix_rows, ...)` on float32 points, with the output rows of the inputs'
    own dtype: float32 rows as lasermix returns them; rows of another dtype (float64) gathered
    from the inputs by an index column carried through the mix, so that their values are kept
    (the mixing itself decides on the float32 coordinates, as mmdet3d's float32 tensors do)."""
    if rows.dtype == np.float32 and mix_rows.dtype == np.float32:
        return mix(rows, *args[:1], mix_rows, *args[1:], **kwargs)
    n = len(rows)
    if n + len(mix_rows) > 1 << 24:
        raise ValueError("points: more than 2**24 points of a dtype other than float32")
    carry = lambda r, start: np.hstack(  # noqa: E731
        [r[:, :3].astype(np.float32), np.arange(start, start + len(r), dtype=np.float32)[:, None]]
    )
    points, labels = mix(carry(rows, 0), *args[:1], carry(mix_rows, n), *args[1:], **kwargs)
    both = np.concatenate([rows, mix_rows.astype(rows.dtype, copy=False)])
    return both[points[:, 3].astype(np.int64)], labels


def _pick_mix(transform: Any, input_dict: dict, name: str) -> dict:
    """mmdet3d's ``transform`` up to the mix: the index drawn, ``pre_transform`` applied."""
    assert "dataset" in input_dict, (
        f"`dataset` is needed to pass through {name}, while not found."
    )
    dataset = input_dict["dataset"]
    index = np.random.randint(0, len(dataset))
    mix_results = dataset.get_data_info(index)
    if transform.pre_transform is not None:
        mix_results.update({"dataset": dataset})
        mix_results = transform.pre_transform(mix_results)
        mix_results.pop("dataset")
    return mix_results


class LaserMix(BaseTransform):
    """LaserMix data augmentation (mmdet3d's ``LaserMix``, on lasermix's core).

    Another scan is picked from the dataset; both are divided into ``num_areas`` bands of
    inclination between ``pitch_angles`` (degrees, [down, up]), and the result takes the even
    bands (0 at the top) from the input and the odd ones from the other scan.

    Args:
        num_areas: the numbers of areas, one drawn per call (``np.random.choice``).
        pitch_angles: [down, up] in degrees.
        pre_transform: transforms (or mmcv configs) applied to the picked scan.
        prob: the probability of mixing.
    """

    def __init__(
        self,
        num_areas: List[int],
        pitch_angles: Sequence[float],
        pre_transform: Optional[Sequence[Any]] = None,
        prob: float = 1.0,
    ) -> None:
        assert isinstance(num_areas, list) and all(
            isinstance(n, int) for n in num_areas
        ), "num_areas should be a list of int."
        self.num_areas = num_areas
        assert len(pitch_angles) == 2, (
            "The length of pitch_angles should be 2, " f"but got {len(pitch_angles)}."
        )
        assert pitch_angles[1] > pitch_angles[0], (
            "pitch_angles[1] should be larger than pitch_angles[0]."
        )
        self.pitch_angles = pitch_angles
        self.prob = prob
        self.pre_transform = None if pre_transform is None else Compose(pre_transform)

    def laser_mix_transform(self, input_dict: dict, mix_results: dict) -> dict:
        """Mixes ``input_dict`` with ``mix_results`` (mmdet3d's ``laser_mix_transform``)."""
        rows, make = _as_array(input_dict["points"])
        mix_rows, _ = _as_array(mix_results["points"])
        num_areas = np.random.choice(self.num_areas, size=1)[0]
        pitch = (float(self.pitch_angles[1]), float(self.pitch_angles[0]))

        def first(a, la, b, lb):
            return _native.lasermix(a, la, b, lb, areas=int(num_areas), pitch=pitch)[0]

        points, mask = _mixed_rows(
            first, rows, mix_rows, input_dict["pts_semantic_mask"], mix_results["pts_semantic_mask"]
        )
        input_dict["points"] = make(points)
        input_dict["pts_semantic_mask"] = mask
        return input_dict

    def transform(self, input_dict: dict) -> dict:
        """Picks another scan from ``input_dict["dataset"]`` and mixes it in."""
        if np.random.rand() > self.prob:
            return input_dict
        mix_results = _pick_mix(self, input_dict, "LaserMix")
        return self.laser_mix_transform(input_dict, mix_results)

    def __repr__(self) -> str:
        return (
            f"{self.__class__.__name__}(num_areas={self.num_areas}, "
            f"pitch_angles={self.pitch_angles}, pre_transform={self.pre_transform}, "
            f"prob={self.prob})"
        )


class PolarMix(BaseTransform):
    """PolarMix data augmentation (mmdet3d's ``PolarMix``, on lasermix's core).

    Another scan is picked from the dataset; with probability ``swap_ratio`` a half plane of
    azimuth is swapped in from it, then with probability ``rotate_paste_ratio`` its points of
    ``instance_classes`` are pasted three times: as they are, and rotated about z by two random
    angles.

    Args:
        instance_classes: the label values of the pasted classes.
        swap_ratio: the probability of the swap.
        rotate_paste_ratio: the probability of the rotate-paste.
        pre_transform: transforms (or mmcv configs) applied to the picked scan.
        prob: the probability of mixing.
    """

    def __init__(
        self,
        instance_classes: List[int],
        swap_ratio: float = 0.5,
        rotate_paste_ratio: float = 1.0,
        pre_transform: Optional[Sequence[Any]] = None,
        prob: float = 1.0,
    ) -> None:
        assert isinstance(instance_classes, list) and all(
            isinstance(c, int) for c in instance_classes
        ), "instance_classes should be a list of int"
        self.instance_classes = instance_classes
        self.swap_ratio = swap_ratio
        self.rotate_paste_ratio = rotate_paste_ratio
        self.prob = prob
        self.pre_transform = None if pre_transform is None else Compose(pre_transform)

    def polar_mix_transform(self, input_dict: dict, mix_results: dict) -> dict:
        """Mixes ``input_dict`` with ``mix_results`` (mmdet3d's ``polar_mix_transform``)."""
        rows, make = _as_array(input_dict["points"])
        mix_rows, _ = _as_array(mix_results["points"])
        if rows.dtype != np.float32 or mix_rows.dtype != np.float32:
            # PolarMix rotates the pasted copies: their coordinates are computed, in float32
            rows = rows.astype(np.float32)
            mix_rows = mix_rows.astype(np.float32)
        points, mask = _native.polarmix_one(
            rows,
            input_dict["pts_semantic_mask"],
            mix_rows,
            mix_results["pts_semantic_mask"],
            instance_classes=self.instance_classes,
            swap_ratio=float(self.swap_ratio),
            rotate_paste_ratio=float(self.rotate_paste_ratio),
            random=np.random.random,
        )
        input_dict["points"] = make(points)
        input_dict["pts_semantic_mask"] = mask
        return input_dict

    def transform(self, input_dict: dict) -> dict:
        """Picks another scan from ``input_dict["dataset"]`` and mixes it in."""
        if np.random.rand() > self.prob:
            return input_dict
        mix_results = _pick_mix(self, input_dict, "PolarMix")
        return self.polar_mix_transform(input_dict, mix_results)

    def __repr__(self) -> str:
        return (
            f"{self.__class__.__name__}(instance_classes={self.instance_classes}, "
            f"swap_ratio={self.swap_ratio}, rotate_paste_ratio={self.rotate_paste_ratio}, "
            f"pre_transform={self.pre_transform}, prob={self.prob})"
        )


def _register() -> None:
    """Registers the transforms in mmdet3d's TRANSFORMS, where mmdet3d imports."""
    try:
        from mmdet3d.registry import TRANSFORMS
    except Exception:
        return
    for name, cls in (("LasermixLaserMix", LaserMix), ("LasermixPolarMix", PolarMix)):
        if TRANSFORMS.get(name) is None:
            TRANSFORMS.register_module(name=name, module=cls)


_register()
