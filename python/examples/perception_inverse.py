"""How well can an action be read off a window of perceived hand positions by a learned model?

An inverse model of perception: a small network from a window of the perceived (filled) end
effector around a step, and the perceived index, thumb and wrist at the step and the next, to the
action taken at that step, trained on one demonstration folder and scored on others the way LBA
scores a policy (27 classes, 5 mm dead band per axis, against each step's `a_star`). No scene is
simulated; numpy only.

    python python/examples/perception_inverse.py TRAIN_FILLED[,TRAIN_FILLED…] TEST_FILLED [TEST_FILLED …]
        [--absolute] [--write-labels FOLDER OUT.json]

The same model, trained on a replayed folder only, is `virl train inverse` (what the onion
pipeline uses); this script keeps the experiments that train it on other folders.

Trained on a folder of the learner watching itself (`cargo run --release -p virl-agents --example
self_observed`, then `virl infill apply`), `a_star` is the learner's own command and the model is
something a learner from video can have. Trained on the demonstrations themselves it uses their
`a_star`, the demonstrator's true actions: an upper bound on what the windows hold, not a method.
`--absolute` adds the end effector's own position and the perceived grip (the model can then also
learn what the actor tends to do where, which does not carry over from one actor to another).
`--write-labels FOLDER OUT.json` writes the trained model's action at every step of FOLDER's
episodes that has a perceived end effector (null elsewhere), keyed `"<subject>/<seed>"`: the
`labels` file of `virl train bc` (`{"labels": "OUT.json"}`), which then learns those actions
instead of the perceived ones.
"""

from __future__ import annotations

import argparse
import glob
import json
import os

import numpy as np

WINDOW = 4  # frames before the step; the window runs to WINDOW + 1 after it
DEADBAND = 0.005


def action_class(a):
    c = np.where(a > DEADBAND, 2, np.where(a < -DEADBAND, 0, 1))
    return c[..., 0] * 9 + c[..., 1] * 3 + c[..., 2]


def features(steps, absolute: bool):
    """Per step with a perceived end effector: (step, the model's input)."""
    n = len(steps)
    nan3 = [np.nan] * 3
    ee = np.array([s["s"]["ee"] if s["s"]["ee"] is not None else nan3 for s in steps])
    kp = np.array([[k if k is not None else nan3 for k in s["keypoints_3d"]] for s in steps])
    for t, s in enumerate(steps):
        if s["s"]["ee"] is None:
            continue
        x = []
        for o in range(-WINDOW, WINDOW + 2):
            x.extend(np.nan_to_num(ee[min(max(t + o, 0), n - 1)] - ee[t]))
        for o in (0, 1):
            for j in (3, 4, 5):  # wrist, index, thumb
                x.extend(np.nan_to_num(kp[min(t + o, n - 1), j] - ee[t]))
        if absolute:
            x.extend(ee[t])
            x.append(1.0 if s["s"].get("held") else 0.0)
        yield t, x


def load(folders: str, absolute: bool):
    """The steps of a folder, or of several joined by commas."""
    xs, ys, raw = [], [], []
    files = [f for folder in folders.split(",") for f in sorted(glob.glob(folder + "/episode_*.json"))]
    for f in files:
        steps = json.load(open(f))["steps"]
        for t, x in features(steps, absolute):
            s = steps[t]
            if s["a_star"] is None or s["a"] is None:
                continue
            xs.append(x)
            ys.append(s["a_star"])
            raw.append(s["a"])
    return np.array(xs), np.array(ys), np.array(raw)


class Mlp:
    def __init__(self, sizes, rng):
        self.layers = [(rng.normal(0, np.sqrt(2 / i), (i, o)), np.zeros(o)) for i, o in zip(sizes, sizes[1:])]
        self.m = [[np.zeros_like(w), np.zeros_like(b)] for w, b in self.layers]
        self.v = [[np.zeros_like(w), np.zeros_like(b)] for w, b in self.layers]
        self.t = 0

    def forward(self, x):
        hs = [x]
        for i, (w, b) in enumerate(self.layers):
            x = x @ w + b
            if i < len(self.layers) - 1:
                x = np.maximum(x, 0)
            hs.append(x)
        return hs

    def step(self, x, y, lr=1e-3):
        hs = self.forward(x)
        g = 2 * (hs[-1] - y) / len(x)
        self.t += 1
        for i in reversed(range(len(self.layers))):
            w, b = self.layers[i]
            grads = (hs[i].T @ g, g.sum(0))
            if i > 0:
                g = (g @ w.T) * (hs[i] > 0)
            for k, (p, gp) in enumerate(zip((w, b), grads)):
                self.m[i][k] = 0.9 * self.m[i][k] + 0.1 * gp
                self.v[i][k] = 0.999 * self.v[i][k] + 0.001 * gp * gp
                mh = self.m[i][k] / (1 - 0.9**self.t)
                vh = self.v[i][k] / (1 - 0.999**self.t)
                p -= lr * mh / (np.sqrt(vh) + 1e-8)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("train")
    ap.add_argument("tests", nargs="+")
    ap.add_argument("--absolute", action="store_true")
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--write-labels", nargs=2, metavar=("FOLDER", "OUT"))
    args = ap.parse_args()
    x, y, _ = load(args.train, args.absolute)
    mu, sd = x.mean(0), x.std(0) + 1e-9
    tests = [(f, *load(f, args.absolute)) for f in args.tests]
    rng = np.random.default_rng(args.seed)
    net = Mlp([x.shape[1], 256, 256, 3], rng)
    xz, ys = (x - mu) / sd, y * 100  # actions in cm
    for f, _, ty, ta in tests:
        print(f"{f}: the perceived actions agree with a_star in {np.mean(action_class(ta) == action_class(ty)):.1%} of {len(ty)} steps")
    for epoch in range(1, args.epochs + 1):
        order = rng.permutation(len(xz))
        for s in range(0, len(order), 256):
            b = order[s : s + 256]
            net.step(xz[b], ys[b])
        if epoch % 10 == 0:
            scores = []
            for f, tx, ty, _ in tests:
                p = net.forward((tx - mu) / sd)[-1] / 100
                scores.append(f"{np.mean(action_class(p) == action_class(ty)):.1%}")
            print(f"epoch {epoch}: the model's actions agree with a_star in " + ", ".join(scores))
    if args.write_labels:
        folder, out = args.write_labels
        labels = {}
        for f in sorted(glob.glob(folder + "/episode_*.json")):
            d = json.load(open(f))
            rows = list(features(d["steps"], args.absolute))
            actions = [None] * len(d["steps"])
            if rows:
                p = net.forward((np.array([x for _, x in rows]) - mu) / sd)[-1] / 100
                for (t, _), a in zip(rows, p):
                    actions[t] = [float(v) for v in a]
            labels[f"{d['subject']}/{d['seed']}"] = actions
        tmp = out + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(labels, fh)
        os.replace(tmp, out)
        print(f"labels for {len(labels)} episodes of {folder}: {out}")


if __name__ == "__main__":
    main()
