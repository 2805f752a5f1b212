"""Reference generators and the data they store: what the tests compare the models with.

Each generator is a module run from the repository root as ``python -m references.<name>``; its stored
data lies beside it (JSON or CSV) and is versioned with the code.

* :mod:`references.contact_references` -- CONTACT's squeal-loop runs (lagged, implicit, to the decided
  state) on the reference grid, ``contact_references.json`` (``tests/test_spoint_vs_contact.py``,
  ``tests/test_linear_stability.py``, ``tests/test_spoint_t.py``); about 1 h of CPU;
* :mod:`references.squeal_point_models` -- SPOINT and SPOINT-T implicit and with the paper's one-step lag,
  ``squeal_point_models.json``; about 3 min;
* :mod:`references.plot_contact_response` -- the contact transfer functions of CONTACT, SPOINT, FASTSIM and
  SPOINT-T, ``contact_response.csv`` (``tests/test_contact_response.py``, ``tests/test_spoint_t.py``) and
  the figure ``docs/contact_response.png``; about 15 min.

``kernels/`` never imports this package (``tests/test_architecture.py``): references are checked against,
never computed from.
"""
