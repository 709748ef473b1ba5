"""An online semi-supervised LaserMix training loop (mean teacher), on the `lasermix` package.

Run it from the repository root (ROOT defaults to fixtures/semantickitti-tiny):

    .venv/bin/python examples/python/online_loop.py [ROOT]

As the LaserMix paper trains: a teacher predicts pseudo-labels for unlabeled scans; each
unlabeled scan is mixed with a labeled one by inclination areas (`lasermix.lasermix`); the
student learns from labeled scans and from the mixed scans; the teacher follows the student
(exponential moving average); validation scores with `lasermix.Confusion`. With torch
installed the data goes through `torch.utils.data.DataLoader(num_workers=2)` and the mixing
happens online in its workers; without torch the same datasets are iterated in plain Python.
"""

import sys
from pathlib import Path

import numpy as np

import lasermix

try:
    import torch.utils.data as tud
except ImportError:  # numpy alone: plain Python iteration below
    tud = None

ROOT = Path(sys.argv[1]) if len(sys.argv) > 1 else (
    Path(__file__).resolve().parents[2] / "fixtures" / "semantickitti-tiny")

class TableModel:
    """A STAND-IN for a segmentation network: per-beam majority class, in (beam row, range bin)
    cells. A real loop uses the teacher and student networks (e.g. FIDNet, Cylinder3D) here."""

    EDGES = np.arange(5.0, 80.0, 5.0)  # 16 range bins of 5 m

    def __init__(self):
        self.counts = np.zeros((64, len(self.EDGES) + 1, 20))

    def cells(self, points):
        row = lasermix.range_image(points)["point_pixel"][:, 0]  # the point's beam (row)
        return row, np.digitize(np.linalg.norm(points[:, :3], axis=1), self.EDGES)

    def fit(self, points, labels):  # the "student step": one update from labeled points
        np.add.at(self.counts, (*self.cells(points), labels), 1)

    def predict(self, points):
        votes = self.counts[self.cells(points)][:, 1:]  # never predict "ignore"
        pred = votes.argmax(1) + 1
        pred[votes.sum(1) == 0] = self.counts[..., 1:].sum((0, 1)).argmax() + 1  # empty cell
        return pred.astype(np.uint8)

    def follow(self, student, momentum=0.9):  # mean teacher: EMA of the student's weights
        self.counts = momentum * self.counts + (1 - momentum) * student.counts


class Scans(tud.Dataset if tud else object):
    """Scans `indices` of a lasermix Dataset, with class-index labels from the dataset's label
    map (raw SemanticKITTI ids -> 19 classes, 0 = ignore). A lasermix Dataset pickles, so
    spawned workers open it again; forked ones share the parent's."""

    def __init__(self, ds, indices):
        self.ds, self.indices = ds, list(indices)

    def __len__(self):
        return len(self.indices)

    def scan(self, i):
        return self.ds[self.indices[i]]

    def __getitem__(self, i):
        s = self.scan(i)
        return {"id": s.id, "points": s.points, "labels": self.ds.classes(s.labels)}


class MixedScans(Scans):
    """Unlabeled scans, each mixed online (in __getitem__, so in the workers) with a random
    labeled scan; the teacher's pseudo-labels stand in for the missing labels. Workers hold a
    copy of the teacher made when the epoch's iterator starts; a real loop with a teacher
    network on the GPU would load here and predict + mix in the main process instead."""

    def __init__(self, ds, indices, labeled, teacher):
        super().__init__(ds, indices)
        self.labeled, self.teacher, self.epoch = labeled, teacher, 0

    def __getitem__(self, i):
        rng = np.random.default_rng((self.epoch, i))
        a = self.labeled[int(rng.integers(len(self.labeled)))]
        u = self.scan(i)  # its labels, if the files have any, are never read
        pseudo = self.teacher.predict(u.points)  # pseudo-labels stand in as B's labels
        # the dataset's own pitch range: nuScenes' +10/-30 degrees, an Ouster's FOV
        mixes = lasermix.lasermix(a["points"], a["labels"], u.points, pseudo,
                                  areas=(3, 4, 5, 6), pitch=self.ds.pitch,
                                  seed=self.epoch, pair=i)
        return {"id": f"{a['id']}+{u.id}", "mixes": mixes}


def collate(items):  # point clouds differ in size: keep lists, don't stack
    return {key: [item[key] for item in items] for key in items[0]}


def batches(dataset, batch_size, persistent=False):
    if tud:
        return tud.DataLoader(dataset, batch_size=batch_size, shuffle=True, num_workers=2,
                              collate_fn=collate, persistent_workers=persistent)
    return (collate([dataset[i] for i in range(j, min(j + batch_size, len(dataset)))])
            for j in range(0, len(dataset), batch_size))


def cycle(dataset, batch_size):  # labeled batches, endlessly (torch: workers kept alive)
    loader = batches(dataset, batch_size, persistent=True)
    while True:
        yield from loader
        if not tud:  # a plain generator is spent after one pass
            loader = batches(dataset, batch_size)


def validate(model, dataset):
    # One Confusion per scan, merged with `+` as workers' or ranks' matrices would be.
    # (A real loop validates on a held-out split; the fixture is too small for one.)
    total = lasermix.Confusion("semantickitti")
    for scan in (dataset[i] for i in range(len(dataset))):
        conf = lasermix.Confusion("semantickitti")
        conf.add(model.predict(scan["points"]), scan["labels"])  # class indices, 0 = ignore
        total = total + conf
    return total.result()


def main():
    ds = lasermix.open(ROOT)
    n = len(ds)
    labeled = Scans(ds, range(0, n, 3))  # 1 in 3 labeled: 2 of the fixture's 6 scans
    student, teacher = TableModel(), TableModel()
    for scan in (labeled[i] for i in range(len(labeled))):  # warm-up on the labeled set,
        student.fit(scan["points"], scan["labels"])  # so the first pseudo-labels mean something
    teacher.follow(student, momentum=0.0)  # the teacher starts as a copy of the student
    unlabeled = MixedScans(ds, [i for i in range(n) if i % 3], labeled, teacher)
    print(f"{ROOT}: {len(labeled)} labeled, {len(unlabeled)} unlabeled scans, "
          f"{'torch DataLoader, 2 workers' if tud else 'plain Python (no torch)'}")
    step, labeled_batches = 0, cycle(labeled, 2)
    for epoch in range(3):
        unlabeled.epoch = epoch  # workers start anew each epoch: they see this and the teacher
        for mix, lab in zip(batches(unlabeled, 2), labeled_batches):
            step += 1
            for points, labels in zip(lab["points"], lab["labels"]):
                student.fit(points, labels)  # supervised loss on labeled scans
            sizes = []
            for pair in mix["mixes"]:
                for points, labels in pair:  # both LaserMix outputs of each pair
                    student.fit(points, labels)  # loss on mixed scans vs mixed labels
                    sizes.append(len(points))
            teacher.follow(student)  # EMA update after the student step
            print(f"iter {step} (epoch {epoch}): {len(lab['points'])} labeled + "
                  f"{len(sizes)} mixed scans, points per mixed scan {sizes}")
    result = validate(teacher, labeled)
    print(f"validation on {result['scans']} labeled scans ({result['points']} points): "
          f"mIoU {100 * result['miou']:.1f}%, accuracy {100 * result['accuracy']:.1f}%")


if __name__ == "__main__":
    main()
