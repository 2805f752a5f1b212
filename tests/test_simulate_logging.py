"""A long simulate() says how far it is: case-by-case models (CONTACT) every 10 % at INFO."""

import logging

from kernels import default_case, simulate


def test_contact_simulate_logs_every_tenth(caplog):
    caplog.set_level(logging.INFO, logger="kernels")
    case = default_case(duration=0.004)  # 111 steps
    simulate(case, "contact")
    recs = [r.getMessage() for r in caplog.records if r.name == "kernels.squeal.simulate"]
    assert len(recs) == 10 and recs[0].startswith("contact mu = 0.4, gy = -0.01, 50 km/h: step 11/111 (10 %)")
    caplog.clear()
    simulate(case, "spoint")  # a batch model's numpy reference: DEBUG only
    assert not [r for r in caplog.records if r.name == "kernels.squeal.simulate"]
