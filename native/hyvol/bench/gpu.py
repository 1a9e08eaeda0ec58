"""The GPU set as one command (``hyvol bench gpu``, within 8 minutes on one H100 and 16
cores): the index build at 16 cores up to 2048^3 (``hyvol bench build``), Table 1, Figs. 3,
1, 5 and 4, accuracy, the interactive session, auto and the hard scenes, each at full size as
far as the budget allows — a step starts only with the time it needs left, and runs in its own process
under what remains."""
from __future__ import annotations

from . import _runner

CUDA_HW = ["--res", "2160", "--backend", "cuda", "--filter", "hw"]

STEPS = [   # name, argv, least seconds worth starting with, most seconds it may take
    ("build", ["build", "--sizes", "256,512,1024,2048", "--repeat", "2", "--no-study"], 60, 150),
    ("table1", ["table1", "--datasets", "aneurism,bonsai,smoke,nbody-256,nbody-512,nbody-1024,nbody-2048"], 30, 90),
    ("fig3", ["fig3", "--datasets", "aneurism,bonsai,smoke,nbody-1024", *CUDA_HW], 45, 120),
    ("fig1", ["fig1", "--datasets", "nbody-1024", "--res", "512", "--oracle-stride", "2", "--backend", "cuda"], 40, 90),
    ("accuracy", ["accuracy", "--datasets", "bonsai,nbody-512", "--res", "512", "--stride", "4",
                  "--backend", "cuda"], 40, 90),
    ("fig5", ["fig5", "--n", "1024", *CUDA_HW], 40, 120),
    ("fig3-2048", ["fig3", "--datasets", "nbody-2048", "--append", *CUDA_HW], 45, 90),
    ("interactive", ["interactive", "--datasets", "nbody-1024", "--edits", "100", "--moves", "100", *CUDA_HW], 30, 90),
    ("fig4", ["fig4", "--datasets", "smoke,nbody-1024", "--repeat", "2"], 20, 60),
    # The paper's own sweep at 2048^3: about 8 s per scene on an H100 host (volume generation included).
    ("fig5-2048", ["fig5", "--n", "2048", "--append", *CUDA_HW], 90, 150),
    ("auto", ["auto", *CUDA_HW, "--edits", "2", "--fit"], 60, 150),
    ("stability", ["stability", "--n", "128", "--res", "256", "--backend", "cuda"], 20, 60),
]


def add_arguments(p):
    _runner.add_arguments(p, budget_s=470)


def run(args) -> int:
    return _runner.run_steps(STEPS, args)
