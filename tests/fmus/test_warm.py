"""Warm starts from saved FMU states (issue #19, point 7): bitwise the cold runs."""

import pytest

from orchestrator.cosim import warm
from orchestrator.cosim.master import simulate
from orchestrator.cosim.figure2 import figure2_system
from orchestrator.tuning.fitness import run_fitness, set_genes


@pytest.mark.parametrize("fmus", ["native", "python"])
def test_warm_runs_are_bitwise_the_cold_ones(fmu_dir, fmus):
    """A tune-like sequence: the tracker's gains change between runs (that component is
    initialised again), and a repeated gain set (every component restored, after a run
    that changed the tracker's state); every run's data and parameters as cold ones."""
    system = figure2_system("lemniscate", "pid", fmus=fmus)
    system.stop = 0.5
    gains = [(25.0, 0.1, 2.0), (30.0, 0.2, 2.5), (30.0, 0.2, 2.5), (25.0, 0.1, 2.0)]
    restored = 0
    for g in gains:
        s = system.copy()
        set_genes(s, "pid", g)
        cold = simulate(s)
        before = {n: e.slave for n, e in warm.pool()._entries.items()}
        hot = simulate(s, warm=True)
        after = {n: e.slave for n, e in warm.pool()._entries.items()}
        restored += sum(before.get(n) is after[n] for n in after)
        assert hot.data.tobytes() == cold.data.tobytes()
        assert hot.parameters == cold.parameters
    assert restored >= 5 * 3 + 1  # the runs after the first reused the untouched components
    warm.pool().close()


def test_run_fitness_is_warm_and_the_same(fmu_dir):
    """tune's evaluation (warm) gives the fitness of a cold simulation of the same genes."""
    from orchestrator.tuning.fitness import fitness_44
    system = figure2_system("lemniscate", "pid", fmus="native")
    system.stop = 1.0
    set_genes(system, "pid", (25.47, 0.1201, 2.23))
    f, reason, t_end = run_fitness(system, "pid")
    cold = simulate(system)
    comp, var, e_max = system.monitor
    assert f == fitness_44(cold.column(f"{comp}.{var}"), system.step, system.stop,
                           cold.completed, cold.t_end, e_max)
    assert warm.pool()._entries  # the evaluation kept its instances
    warm.pool().close()
    assert not warm.pool()._entries
