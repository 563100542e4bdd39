#!/usr/bin/env python3
"""The best memoryless prediction of the planted gesture from the planted prosody on a synthetic corpus.

Reads `truth/<story>/labels.csv` of a corpus made by `headgesture corpus synth` (stories 1..n-1 train, the
last one test, as the manifest splits them by default), takes argmax_g P(g | p) over the training frames
and prints the share of test frames it labels correctly, against always answering the most frequent
gesture. This bounds what any per-frame map from prosody pattern to gesture pattern can reach on that
corpus (Γgp may use context and do a little better).

    python3 tools/planted_bayes.py /tmp/sy1
"""
import collections
import csv
import json
import pathlib
import sys


def load(corpus, story):
    path = corpus / "truth" / story / "labels.csv"
    rows = [r for r in csv.reader(l for l in path.open() if not l.startswith("#"))][1:]
    return [(int(r[2]), int(r[3])) for r in rows]  # (gesture, prosody) per video frame


def main():
    corpus = pathlib.Path(sys.argv[1])
    manifest = json.loads((corpus / "corpus.json").read_text())
    train = [s["id"] for s in manifest["stories"] if s.get("split", "train") == "train"]
    test = [s["id"] for s in manifest["stories"] if s.get("split") == "test"]
    tr = [x for s in train for x in load(corpus, s)]
    te = [x for s in test for x in load(corpus, s)]
    counts = collections.Counter((p, g) for g, p in tr)
    best = {}
    for (p, g), c in counts.items():
        if c > counts.get((p, best.get(p)), -1):
            best[p] = g
    majority = collections.Counter(g for g, _ in tr).most_common(1)[0][0]
    acc = sum(best.get(p) == g for g, p in te) / len(te)
    maj = sum(g == majority for g, _ in te) / len(te)
    print(json.dumps({"test_frames": len(te), "argmax_p_g_given_p": acc, "majority": maj}))


if __name__ == "__main__":
    main()
