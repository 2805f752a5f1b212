"""The sweep store: one xarray Dataset in a zarr (v3) group at any fsspec URL.

Layout (dimension ``case``, one entry per simulated case, in run order)::

    coordinates  case (int 0..n-1), case_key (str), one per Case parameter: speed, dx, preload, gx,
                 gy, gw, mu, duration, model (str), contact_offset, rail_contact_offset,
                 rail_model (str),
                 tangential_stiffness_factor, ..., material_E, material_nu, material_rho,
                 geometry_wheel_radius, geometry_rail_crown_radius, geometry_wheel_profile_radius
    data         every metric of kernels.squeal.metrics.METRICS and of the linear pre-screen,
                 kernels.stability.LINEAR_METRICS (float64, NaN until done; a case holds those of its
                 ``analysis``, ``computes``: the time loop's or the linear ones), status (int8:
                 0 pending, 1 done, 2 failed), reason (str), runtime (s), written_at (POSIX s),
                 friction_curve (int32 index into ``curve``, -1 if none)
    optional     F2_tail, F3_tail (case, tail_step) N with coordinates tail_step (int, steps before the
                 last) and tail_time (case, tail_step) s relative to the end of the case
    envelope     F2_envelope (case, envelope_window) float32 dB re 1 N, the state monitor's level per 12 ms
                 window over the whole run (NaN after the case stopped), with coordinates envelope_window
                 (int) and envelope_time (case, envelope_window) s, the window's centre from the start;
                 as many windows as the longest cap holds (absent in stores made before it)
    wheel modes  sound_power_mode (case, wheel_mode) W with coordinates wheel_mode (int),
                 wheel_mode_frequency (Hz), wheel_mode_nodal_diameters (the default wheel's modes)
    friction     friction_s, friction_mu (curve, curve_point), friction_coulomb_mu, friction_source (curve)
    attrs        spec_name, spec_text, spec_hash, spec_history, axes, settings, chunk_size, code_version,
                 created, machine, Conventions, title; calibrations (JSON: the per-contact calibrations
                 of the models that need one, SPOINT-T's tables, one per Case.friction_key, with units)

Concurrency and integrity contract (zarr has no locking and loses data silently when two writers share
a chunk):

* one writer per store: :mod:`services.lock` (a lock object ``.squeal-lock.json`` inside the store);
  the holder alone creates, extends, repairs and commits;
* the **commit**: the consolidated metadata in the root ``zarr.json`` is the dataset every reader sees
  (:func:`open_dataset` refuses a store without it), and only :func:`_commit` writes it, in one atomic
  object write. :func:`create` writes everything first and commits last, so a kill leaves an
  uncommitted store that the next run recreates; :func:`extend` only appends (resizes arrays, writes
  entries past the committed length) before its commit, so a kill leaves the old dataset readable and
  the extension to be redone;
* results: every write is a region write of one ``case`` chunk by that chunk's single owner
  (:func:`write_chunk`); ``status`` is written after the other variables of a chunk, so a writer
  killed half-way leaves its cases pending; zarr's local store writes each chunk atomically
  (temporary file + rename), an object store's PUT is atomic;
* integrity: every chunk carries a CRC-32C checksum (zarr's ``crc32c`` codec, checked on every read);
  :func:`verify` also checks what is marked done (its results present) and that every case's parameters
  still hash to its ``case_key``, and the friction curves in use; :func:`repair` sets the cases of
  damaged result chunks pending again, so a resume recomputes them (and the runner derives lost
  friction curves again);
* readers never show a lost value as a blank: :func:`open_dataset` refuses a store with
  :func:`lost_values` (naming variable, cases and file), ``squeal status`` lists them;
* an extension is sized from the commit (never from arrays an interrupted extension grew), and
  :func:`_commit` refuses arrays that disagree on a dimension's size;
* a failed write (disk full ...) is a :class:`StoreWriteError` naming the store, what was being
  written and what is kept.

The package, one module per job (each imports only those listed before it):

* :mod:`.urls` -- URLs and storage options, the store's state, atomic object writes, the errors;
* :mod:`.schema` -- the variables, their attributes and encoding, provenance;
* :mod:`.integrity` -- damage (:func:`verify`) and :func:`repair`;
* :mod:`.views` -- reading: :func:`open_dataset`, values, status, the gridded view;
* :mod:`.commit` -- the writes: :func:`create`, :func:`extend`, :func:`write_chunk`, the commit, and
  :func:`upgrade` (the schema's migration: it reads the committed dataset and commits, so it is a write).

This face re-exports what callers use (``from services import store as st; st.open_dataset(...)``;
``_commit`` and ``_wheel_modes`` for the tests that use them). A test that replaces a function replaces it
where its caller looks it up: the runner and the CLI call through this face (``st.create``,
``st.write_chunk``); the store's own object writes outside zarr call ``urls._put_atomic`` through its
module, so ``st.urls._put_atomic`` is the one name to patch.
"""

from . import commit, integrity, schema, urls, views  # noqa: F401  (the modules, for tests that patch them)
from .commit import (_commit, check_extend, check_target, create, extend, rewrite_friction, upgrade,  # noqa: F401
                     write_chunk)
from .integrity import Damage, Verification, dimension_conflicts, meta_file, repair, verify  # noqa: F401
from .schema import (CALIBRATION_UNITS, CASE_ARRAYS, DONE, ENVELOPES, FAILED, FRICTION_VARS,  # noqa: F401
                     MODE_ARRAYS, PENDING, RESULT_ATTRS, STATUS_ATTRS, STATUS_NAMES, TAILS, _wheel_modes, computes,
                     envelope_width, n_wheel_modes)
from .urls import (LOCK_NAME, StoreDamaged, StoreWriteError, check_out_dir, exists, fs_root,  # noqa: F401
                   is_local, quiet, read_json, resolve_url, state)
from .views import (SweepInfo, calibrations, case_of, case_status, chunk_slices, flags,  # noqa: F401
                    friction_curves, gridded, lost_values, missing_result, open_dataset, open_grid, pending,
                    sweep_info, values)
