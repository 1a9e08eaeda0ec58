"""The CPU-sized set of every suite (what ``make bench`` runs): each suite in its own process
at sizes this 2-core host finishes in 3-10 minutes (by its load), CSV + PNG under
bench/results/."""
from __future__ import annotations

from . import _runner

STEPS = [
    ("table1", ["table1", "--datasets", "aneurism,bonsai,smoke,nbody-256,nbody-512,nbody-1024"], 20),
    ("fig4", ["fig4", "--datasets", "aneurism,bonsai,smoke,nbody-256,nbody-512,nbody-1024", "--repeat", "3"], 20),
    ("fig3", ["fig3", "--res", "256", "--backend", "cpu"], 30),
    ("fig5", ["fig5", "--n", "128", "--res", "256", "--backend", "cpu"], 30),
    ("fig1", ["fig1", "--datasets", "nbody-256,aneurism", "--res", "256", "--backend", "cpu"], 20),
    ("cells", ["cells", "--datasets", "aneurism,bonsai,smoke,nbody-256,nbody-512,nbody-1024"], 20),
    ("accuracy", ["accuracy", "--res", "192", "--backend", "cpu"], 30),
    ("stability", ["stability", "--n", "96", "--res", "128", "--backend", "cpu"], 30),
    ("interactive", ["interactive", "--datasets", "nbody-256", "--edits", "30", "--moves", "30",
                     "--backend", "cpu"], 20),
    ("cycles", ["cycles", "--datasets", "bonsai", "--res", "512", "--samples", "16"], 60),
    ("auto", ["auto", "--res", "256", "--backend", "cpu"], 60),
]


def add_arguments(p):
    _runner.add_arguments(p, budget_s=3600)


def run(args) -> int:
    return _runner.run_steps(STEPS, args)
