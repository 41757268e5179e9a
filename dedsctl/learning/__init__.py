"""On-line learning in the DEDS supervisor (paper 001, Sections 4.1-6); never imports a simulator.

Modules, one job each:

* :mod:`~dedsctl.learning.model` -- counts, p̂, Q(x,a,y) and Q(x,a) = Σ_y p̂ Q(x,a,y);
* :mod:`~dedsctl.learning.exploration` -- the ε schedule and evaluation phase;
* :mod:`~dedsctl.learning.tasks` -- rewards by name (``turn-ccw``, ``turn-cw``, yours);
* :mod:`~dedsctl.learning.actions` -- supervisor-enabled (or all) actions per state;
* :mod:`~dedsctl.learning.value_iteration` -- value iteration on the empirical model (optimistic too);
* :mod:`~dedsctl.learning.planning` -- planning after every step, R-max / UCB exploration;
* :mod:`~dedsctl.learning.analysis` -- a policy's long-run rate and central cycle;
* :mod:`~dedsctl.learning.learner` -- the Q-learning loop on a backend (ε-greedy or optimistic);
* :mod:`~dedsctl.learning.metrics` -- the run summary (the paper's figures);
* :mod:`~dedsctl.learning.rundir` -- atomic files, run directories, versions;
* :mod:`~dedsctl.learning.run` -- new/resume/transfer runs, checkpoints, outputs;
* :mod:`~dedsctl.learning.figures` -- learning curve (Fig. 5) and policy automaton (Fig. 6).
* :mod:`~dedsctl.learning.mmi` -- the multi-modal imperative: per-entity catalogs, eq. 3 (paper 000);
* :mod:`~dedsctl.learning.episodic` -- episodic tabular Q(s, a) paid by the MMI (``train``);
* :mod:`~dedsctl.learning.programfile` -- program.json, a learned program as one action of a later stage.
"""

from dedsctl.learning.actions import ActionSpace
from dedsctl.learning.exploration import EpsilonSchedule
from dedsctl.learning.learner import Learner, LearnerConfig
from dedsctl.learning.model import TransitionModel
from dedsctl.learning.run import execute, new_run, resume_run
from dedsctl.learning.tasks import LinearTask, Task, get_task, register_task, task_names
from dedsctl.learning.value_iteration import value_iteration

__all__ = [
    "ActionSpace",
    "EpsilonSchedule",
    "Learner",
    "LearnerConfig",
    "LinearTask",
    "Task",
    "TransitionModel",
    "execute",
    "get_task",
    "new_run",
    "register_task",
    "resume_run",
    "task_names",
    "value_iteration",
]
