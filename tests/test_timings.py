"""Where a run's time went: the stage accounting of ``montecarlo.timings``."""

import threading
import time

import jax
import jax.numpy as jnp

from spinup_mc.montecarlo import timings


def test_stages_add_up_and_compiles_are_taken_out_of_them():
    with timings.record() as recording:
        with timings.stage("sample"):
            time.sleep(0.05)
            with timings.stage("propagate"):  # nested: counted in the inner stage only
                jax.jit(lambda x: jnp.tanh(x) * 1.625 + 0.125)(jnp.arange(9.0)).block_until_ready()
                time.sleep(0.05)

        def write():
            with timings.stage("write"):  # another thread: the same recording
                time.sleep(0.02)

        worker = threading.Thread(target=write)
        worker.start()
        worker.join()
    table = recording.table()
    assert table["compile"] > 0
    assert 0.045 <= table["sample"] <= 0.5 and 0.045 <= table["propagate"] <= 0.5
    assert 0.015 <= table["write"] <= 0.5
    total = table["sample"] + table["propagate"] + table["compile"]
    assert total <= table["wall"] + 1e-3  # each second counted once
    with timings.stage("sample"):  # outside a recording: nothing recorded, nothing raised
        pass
    assert recording.table()["sample"] == table["sample"]
