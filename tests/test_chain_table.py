"""The actuator chain's table (pipeline/settings/chain.py) and what derives from it."""

import dataclasses

from pipeline.settings.actuators import AcceptanceConfig, ActuatorsConfig, PhysicalBoundsConfig, TruthSpreadConfig
from pipeline.settings.chain import CHAIN, SIGNAL_ORDER, scattered
from pipeline.settings.train import ScatterConfig, TrainingPlantConfig
from pipeline.sim.actuators import PARAMETER_NAMES, STEP_PARAMETERS, ActuatorBank, ActuatorParams
from pipeline.sim.compiled import Actuators
from pipeline.sim.scatter import EffectScatter


def names(schema) -> list[str]:
    return [f.name for f in dataclasses.fields(schema)]


def test_every_list_of_the_elements_is_the_tables():
    assert names(ActuatorParams)[:-1] == list(PARAMETER_NAMES) == [e.param for e in CHAIN]
    assert [e.position for e in SIGNAL_ORDER] == list(range(1, len(CHAIN) + 1))  # one place each, no gap
    assert set(ActuatorBank.VARIABLE_PER_RUN) == {e.param for e in CHAIN if e.per_run}
    assert [e.label for e in CHAIN if e.nominal] == names(ActuatorsConfig)[1:1 + sum(e.nominal for e in CHAIN)]
    assert names(TruthSpreadConfig)[:-1] == [e.truth_spread.key for e in CHAIN]
    assert names(AcceptanceConfig) == names(PhysicalBoundsConfig) == [e.label for e in CHAIN]
    switches = [e.switch for e in SIGNAL_ORDER if e.switch]
    assert names(TrainingPlantConfig)[1:1 + len(switches)] == switches
    chain_scatters = {e.scatter.key for kind in ("relative", "gain_db", "steps") for e in scattered(kind)}
    assert chain_scatters <= set(names(ScatterConfig)) and names(ScatterConfig) == names(EffectScatter)
    assert set(STEP_PARAMETERS) <= set(Actuators._fields)
    assert set(ActuatorBank(ActuatorParams(), 1e-3, 1, 2).step_parameters()) == set(STEP_PARAMETERS)


def test_the_identify_tolerances_and_bounds_are_the_rows_defaults():
    """A new element needs no key in conf/identify: the composed identify.acceptance and identify.bounds are each
    row's ``acceptance`` and ``bounds`` (the values params.yaml shows), and a relative bound's kind is the row's."""
    from pipeline.config import compose_config

    identify = compose_config().identify
    for e in CHAIN:
        assert getattr(identify.acceptance, e.label) == e.acceptance, e.label
        assert list(getattr(identify.bounds, e.label)) == list(e.bounds), e.label
        assert e.tolerance in ("rel", "abs") and e.bounds[0] <= e.bounds[1]
    assert compose_config(["identify.acceptance.backlash_deg=0.3"]).identify.acceptance.backlash_deg == 0.3
