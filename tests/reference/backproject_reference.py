#!/usr/bin/env python3
"""numpy ports of the two references `lasermix eval --backproject nla|knn` follows, line by line,
for tests/eval_backproject_reference.rs (torch is not needed: F.unfold, topk, gather,
scatter_add_, argmax and torch.sum are ported below).

- RangeNet++ KNN: PRBonn/lidar-bonnetal, train/tasks/semantic/postproc/KNN.py, commit
  922175f482db84089b277e17d1722decc494fdd1
  (https://github.com/PRBonn/lidar-bonnetal/blob/922175f482db84089b277e17d1722decc494fdd1/train/tasks/semantic/postproc/KNN.py);
  FIDNet ships the same code (placeforyiming/IROS21-FIDNet-SemanticKITTI, postproc/KNN.py,
  commit cd1222c9103114eefc39f6db3ab30760f07c1ef7).
- FIDNet NLA: placeforyiming/IROS21-FIDNet-SemanticKITTI, semantic_inference.py (the
  `if args.if_KNN==2:` branch) and utils.py `NN_filter`, commits
  35db19368ce908917768af7c9e0fec871b977a85 (window ranges = proj_range) and
  8ee6efcc6db783cee54cdf18072da8fd2f2328b6 (window ranges = proj_range / 80 * 80 in float32:
  `range_img = FF.to_tensor(A.proj_range/80.0)`, `t_1 = range_img*80.0`), written `--nla80`.

Usage: backproject_reference.py DIR --classes C [--knn K,SEARCH,SIGMA,CUTOFF]... [--weights S,SIGMA]...
DIR holds little-endian raw arrays: proj_range.f32 (H*W), unproj_range.f32 (P), proj_argmax.u8
(H*W, the pixel classes 0..C), px.i32 and py.i32 (P), meta.json {"H", "W"}. Writes nla.u8,
nla80.u8, knn<i>.u8 (one per --knn, classes per point) and weights<i>.f32 (1 - the Gaussian
kernel, flattened) into DIR; prints a JSON summary (with the f32 bits of each --weights
kernel).
"""
import json
import math
import sys

import numpy as np


# ---------------------------------------------------------------- torch primitives, ported


def unfold(img, k):
    """F.unfold(img[None, None, ...], kernel_size=(k, k), padding=(p, p)), stride 1, p = (k-1)/2:
    [1, k*k, H*W], channel i*k + j = the padded image shifted by (i, j) (row-major kernel),
    column r*W + c = output pixel (r, c); the padding is zeros."""
    H, W = img.shape
    p = int((k - 1) / 2)
    padded = np.zeros((H + 2 * p, W + 2 * p), dtype=img.dtype)
    padded[p:p + H, p:p + W] = img
    out = np.empty((1, k * k, H * W), dtype=img.dtype)
    for i in range(k):
        for j in range(k):
            out[0, i * k + j] = padded[i:i + H, j:j + W].reshape(-1)
    return out


def ceil_log2(x):
    # c10 utils::CeilLog2
    if x <= 2:
        return 1
    return int(x - 1).bit_length()


def multi_row_sum(load, nrows, size, zero):
    """aten/src/ATen/native/cpu/SumKernel.cpp `multi_row_sum` (torch >= 1.8), element (i, k) =
    load(i, k)."""
    num_levels = 4
    level_power = max(4, ceil_log2(size) // num_levels)
    level_step = 1 << level_power
    level_mask = level_step - 1
    acc = [[zero() for _ in range(nrows)] for _ in range(num_levels)]
    i = 0
    while i + level_step <= size:
        for _ in range(level_step):
            for k in range(nrows):
                acc[0][k] = acc[0][k] + load(i, k)
            i += 1
        for j in range(1, num_levels):
            for k in range(nrows):
                acc[j][k] = acc[j][k] + acc[j - 1][k]
                acc[j - 1][k] = zero()
            mask = level_mask << (j * level_power)
            if (i & mask) != 0:
                break
    while i < size:
        for k in range(nrows):
            acc[0][k] = acc[0][k] + load(i, k)
        i += 1
    for j in range(1, num_levels):
        for k in range(nrows):
            acc[0][k] = acc[0][k] + acc[j][k]
    return acc[0]


def row_sum(load, size, zero):
    """SumKernel.cpp `row_sum`: ilp_factor 4."""
    ilp = 4
    size_ilp = size // ilp
    partial = multi_row_sum(lambda i, k: load(i * ilp + k), ilp, size_ilp, zero)
    for i in range(size_ilp * ilp, size):
        partial[0] = partial[0] + load(i)
    for k in range(1, ilp):
        partial[0] = partial[0] + partial[k]
    return partial[0]


def torch_sum_f32(x, lanes=8):
    """torch.sum of a contiguous float32 tensor on the CPU (SumKernel.cpp `cascade_sum` ->
    `vectorized_inner_sum` with Vectorized<float> of `lanes` lanes: 8 with AVX2, 16 with
    AVX-512), float32 throughout."""
    x = np.ascontiguousarray(x, dtype=np.float32).reshape(-1)
    n = x.size
    f32 = np.float32
    if n < lanes:
        # scalar_inner_sum -> row_sum of scalars
        return row_sum(lambda i: x[i], n, lambda: f32(0))
    nv = n // lanes
    vec = row_sum(lambda i: x[i * lanes:(i + 1) * lanes], nv, lambda: np.zeros(lanes, f32))
    final = f32(0)
    for k in range(nv * lanes, n):
        final = f32(final + x[k])
    for v in vec:
        final = f32(final + v)
    return final


def exp_f32(x):
    """torch.exp on float32: its vectorised expf is accurate to 1 ulp; here correctly rounded
    (exp in float64, rounded once), which is what it gives at the kernel's arguments."""
    return np.exp(x.astype(np.float64)).astype(np.float32)


def topk_smallest_unsorted(values, k):
    """values.topk(k, dim=1, largest=False, sorted=False) as CUDA computes it
    (aten/src/ATen/native/cuda/TensorTopK.cu `gatherTopK`: radix-select the k-th value, then
    every value strictly below it, then values equal to it in index order until k are taken:
    boundary ties go to the lowest index). Returns [1, k, P] indices, ascending (the order does
    not matter to the gather / scatter_add_ that follow). Ties are left to std::nth_element on
    the CPU (aten/src/ATen/native/TopKImpl.h); see `vote_changing_ties` in knn_forward."""
    v = values[0]
    kth = np.partition(v, k - 1, axis=0)[k - 1]
    less = v < kth
    eq = v == kth
    need = k - less.sum(axis=0)
    take = less | (eq & (np.cumsum(eq, axis=0) <= need))
    assert (take.sum(axis=0) == k).all()
    idx = np.nonzero(take.T)[1].reshape(-1, k).T
    return idx[None, ...]


def nth_element_topk(values, k):
    """The CPU topk's choice for one slice (aten/src/ATen/native/TopKImpl.h: k * 64 > size, so
    std::nth_element(begin, begin + k - 1, end) on (value, index) pairs comparing values, NaN
    last), ported from libstdc++ (bits/stl_algo.h: __introselect with its median-of-three
    __unguarded_partition_pivot and final __insertion_sort). Returns the first k indices."""
    q = [(float(v), j) for j, v in enumerate(values)]

    def less(a, b):
        return (not math.isnan(a[0]) and math.isnan(b[0])) or a[0] < b[0]

    def median_to_first(result, a, b, c):
        if less(q[a], q[b]):
            if less(q[b], q[c]):
                q[result], q[b] = q[b], q[result]
            elif less(q[a], q[c]):
                q[result], q[c] = q[c], q[result]
            else:
                q[result], q[a] = q[a], q[result]
        elif less(q[a], q[c]):
            q[result], q[a] = q[a], q[result]
        elif less(q[b], q[c]):
            q[result], q[c] = q[c], q[result]
        else:
            q[result], q[b] = q[b], q[result]

    def unguarded_partition(first, last, pivot):
        while True:
            while less(q[first], q[pivot]):
                first += 1
            last -= 1
            while less(q[pivot], q[last]):
                last -= 1
            if not first < last:
                return first
            q[first], q[last] = q[last], q[first]
            first += 1

    first, last, nth = 0, len(q), k - 1
    depth_limit = 2 * (len(q).bit_length() - 1)  # std::__lg(n) * 2
    while last - first > 3:
        if depth_limit == 0:
            raise NotImplementedError("libstdc++ would fall back to __heap_select here")
        depth_limit -= 1
        mid = first + (last - first) // 2
        median_to_first(first, first + 1, mid, last - 1)
        cut = unguarded_partition(first + 1, last, first)
        if cut <= nth:
            first = cut
        else:
            last = cut
    # __insertion_sort(first, last)
    for i in range(first + 1, last):
        val = q[i]
        if less(val, q[first]):
            q[first + 1:i + 1] = q[first:i]
            q[first] = val
        else:
            j = i
            while less(val, q[j - 1]):
                q[j] = q[j - 1]
                j -= 1
            q[j] = val
    return [j for _, j in q[:k]]


# ---------------------------------------------------------------- RangeNet++ KNN.py


def get_gaussian_kernel(kernel_size=3, sigma=2, channels=1, lanes=8):
    # Create a x, y coordinate grid of shape (kernel_size, kernel_size, 2)
    x_coord = np.arange(kernel_size)  # torch.arange: int64
    x_grid = np.tile(x_coord, kernel_size).reshape(kernel_size, kernel_size)  # .repeat().view()
    y_grid = x_grid.T
    xy_grid = np.stack([x_grid, y_grid], axis=-1).astype(np.float32)

    mean = (kernel_size - 1) / 2.  # Python floats (f64) ...
    variance = sigma**2.

    # ... cast to float32 where they meet the float32 tensors; pow(2.) is x * x in torch
    d2 = np.square(xy_grid - np.float32(mean))
    d2 = (d2[..., 0] + d2[..., 1]).astype(np.float32)  # torch.sum(dim=-1) of two: a + b
    gaussian_kernel = np.float32(1. / (2. * math.pi * variance)) * \
        exp_f32((-d2) / np.float32(2 * variance))
    gaussian_kernel = gaussian_kernel.astype(np.float32)

    # Make sure sum of values in gaussian kernel equals 1.
    gaussian_kernel = (gaussian_kernel / torch_sum_f32(gaussian_kernel, lanes)).astype(np.float32)

    # Reshape to 2d depthwise convolutional weight
    return gaussian_kernel.reshape(kernel_size, kernel_size)


def inv_gauss(search, sigma, lanes=8):
    return (np.float32(1) - get_gaussian_kernel(search, sigma, 1, lanes)).astype(np.float32)


def knn_forward(params, nclasses, proj_range, unproj_range, proj_argmax, px, py):
    """KNN.forward(proj_range, unproj_range, proj_argmax, px, py); nclasses counts class 0.
    Returns the classes with CUDA's topk, how many points have a tie at the k-th distance whose
    choice can change a vote, and the classes with the CPU's topk (std::nth_element)."""
    knn, search, sigma, cutoff = params["knn"], params["search"], params["sigma"], params["cutoff"]
    H, W = proj_range.shape
    P = unproj_range.shape
    if search % 2 == 0:
        raise ValueError("Nearest neighbor kernel must be odd number")
    pad = int((search - 1) / 2)
    del pad  # unfold pads by (search - 1) / 2 itself

    proj_unfold_k_rang = unfold(proj_range, search)
    idx_list = py * W + px
    unproj_unfold_k_rang = proj_unfold_k_rang[:, :, idx_list]
    # Make non valid (<0) range points extremely big
    unproj_unfold_k_rang[unproj_unfold_k_rang < 0] = float("inf")
    center = int(((search * search) - 1) / 2)
    unproj_unfold_k_rang[:, center, :] = unproj_range
    k2_distances = np.abs(unproj_unfold_k_rang - unproj_range)

    inv_gauss_k = inv_gauss(search, sigma).reshape(1, -1, 1)
    k2_distances = (k2_distances * inv_gauss_k).astype(np.float32)

    knn_idx = topk_smallest_unsorted(k2_distances, knn)

    proj_unfold_1_argmax = unfold(proj_argmax.astype(np.float32), search).astype(np.int64)
    unproj_unfold_1_argmax = proj_unfold_1_argmax[:, :, idx_list]
    knn_argmax = np.take_along_axis(unproj_unfold_1_argmax, knn_idx, axis=1)

    if cutoff > 0:
        knn_distances = np.take_along_axis(k2_distances, knn_idx, axis=1)
        # the Python float meets a float32 tensor: compared in float32
        knn_invalid_idx = knn_distances > np.float32(cutoff)
        knn_argmax[knn_invalid_idx] = nclasses

    # scatter_add_(1, knn_argmax, ones) into [1, nclasses + 1, P]
    knn_argmax_onehot = np.zeros((1, nclasses + 1, P[0]), dtype=np.float32)
    cols = np.broadcast_to(np.arange(P[0]), knn_argmax[0].shape)
    np.add.at(knn_argmax_onehot[0], (knn_argmax[0], cols), np.float32(1))
    # argmax over classes 1..nclasses-1: the first maximum, as torch.argmax documents
    knn_argmax_out = knn_argmax_onehot[:, 1:-1].argmax(axis=1) + 1
    out = knn_argmax_out.reshape(P)

    # points whose k-th distance is tied between a taken and a left position, the tied positions
    # voting for different bins: there the CPU's std::nth_element may pick another set
    d = k2_distances[0]
    bins = unproj_unfold_1_argmax[0]
    if cutoff > 0:
        bins = np.where(d > np.float32(cutoff), nclasses, bins)
    kth = np.take_along_axis(d, knn_idx[0], axis=0).max(axis=0)
    at_kth = d == kth
    taken = np.zeros_like(at_kth)
    np.put_along_axis(taken, knn_idx[0], True, axis=0)
    broken = (at_kth & ~taken).any(axis=0)
    lo = np.where(at_kth, bins, np.iinfo(np.int64).max).min(axis=0)
    hi = np.where(at_kth, bins, -1).max(axis=0)
    tied = np.nonzero(broken & (lo != hi))[0]
    # the CPU topk's choice there (elsewhere the two choices give the same votes)
    out_cpu = out.copy()
    for j in tied:
        votes = np.zeros(nclasses + 1, dtype=np.int64)
        for i in nth_element_topk(d[:, j], knn):
            votes[bins[i, j]] += 1
        out_cpu[j] = votes[1:-1].argmax() + 1
    return out, len(tied), out_cpu


# ---------------------------------------------------------------- FIDNet NLA


def NN_filter(proj_range, semantic_pred, k_size=5):
    semantic_pred = semantic_pred.astype(np.float64)  # .double()
    H, W = proj_range.shape
    proj_unfold_range = unfold(proj_range, k_size).reshape(-1, k_size * k_size, H, W)
    proj_unfold_pre = unfold(semantic_pred, k_size).reshape(-1, k_size * k_size, H, W)
    return proj_unfold_range, proj_unfold_pre


def nla(t_1, proj_range, unproj_range, semantic_pred, proj_x, proj_y):
    """The `if args.if_KNN==2:` loop, vectorised over the points (classes, not yet mapped by
    inv_label_dict): `t_1` is the image NN_filter unfolds, `proj_range` the one the equality
    test reads."""
    proj_unfold_range, proj_unfold_pre = NN_filter(t_1, semantic_pred)
    y_range, x_range = proj_y, proj_x
    same = unproj_range == proj_range[y_range, x_range]
    potential_label = proj_unfold_pre[0, :, y_range, x_range]  # [P, 25]
    potential_range = proj_unfold_range[0, :, y_range, x_range]
    # float32 array minus a float32 scalar, per point; np.argmin: the first minimum
    min_arg = np.argmin(np.abs(potential_range - unproj_range[:, None]), axis=1)
    other = np.take_along_axis(potential_label, min_arg[:, None], axis=1)[:, 0]
    return np.where(same, semantic_pred[y_range, x_range], other).astype(np.uint8)


# ---------------------------------------------------------------- driver


def main(argv):
    d = argv[1]
    classes = None
    knns = []
    weights = []
    i = 2
    while i < len(argv):
        if argv[i] == "--classes":
            classes = int(argv[i + 1])
        elif argv[i] == "--weights":
            sw, sg = argv[i + 1].split(",")
            weights.append((int(sw), float(sg)))
        elif argv[i] == "--knn":
            k, s, sg, c = argv[i + 1].split(",")
            knns.append({"knn": int(k), "search": int(s), "sigma": float(sg), "cutoff": float(c)})
        else:
            raise SystemExit("unknown argument " + argv[i])
        i += 2
    meta = json.load(open(d + "/meta.json"))
    H, W = meta["H"], meta["W"]
    proj_range = np.fromfile(d + "/proj_range.f32", dtype="<f4").reshape(H, W)
    unproj_range = np.fromfile(d + "/unproj_range.f32", dtype="<f4")
    proj_argmax = np.fromfile(d + "/proj_argmax.u8", dtype=np.uint8).reshape(H, W)
    px = np.fromfile(d + "/px.i32", dtype="<i4").astype(np.int64)
    py = np.fromfile(d + "/py.i32", dtype="<i4").astype(np.int64)
    summary = {"points": int(unproj_range.size)}

    pred = proj_argmax.astype(np.int64)
    nla(proj_range, proj_range, unproj_range, pred, px, py).tofile(d + "/nla.u8")
    scaled = ((proj_range / 80.0).astype(np.float32) * np.float32(80.0)).astype(np.float32)
    summary["nla80_changed_pixels"] = int((scaled != proj_range).sum())
    nla(scaled, proj_range, unproj_range, pred, px, py).tofile(d + "/nla80.u8")

    summary["knn"] = []
    for j, p in enumerate(knns):
        out, ties, out_cpu = knn_forward(
            p, classes + 1, proj_range, unproj_range, proj_argmax, px, py)
        out.astype(np.uint8).tofile(d + "/knn%d.u8" % j)
        w = inv_gauss(p["search"], p["sigma"])
        w.reshape(-1).tofile(d + "/weights%d.f32" % j)
        w16 = inv_gauss(p["search"], p["sigma"], lanes=16)
        summary["knn"].append({
            "params": p,
            "vote_changing_ties": ties,
            "cpu_topk_differs": int((out_cpu != out).sum()),
            "avx512_weights_differ": int((w16 != w).sum()),
        })
    summary["weights"] = [
        {"search": sw, "sigma": sg,
         "bits": [int(b) for b in inv_gauss(sw, sg).reshape(-1).view("<u4")]}
        for sw, sg in weights]
    print(json.dumps(summary))


if __name__ == "__main__":
    main(sys.argv)
