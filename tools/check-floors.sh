#!/usr/bin/env bash
# The declared dependency floors, checked: a fresh venv with every runtime and test
# dependency at its floor (constraints/floors.txt, generated from pyproject.toml by
# tools/floors.py), then the fast tests that exercise each dependency there: the simulator
# (pymunk, gymnasium, pydantic), writing and reading logs (mcap, rosbags, isal,
# mcap-ros2-support, pyyaml, hypothesis), parallel reads (joblib, dask), learn and the
# estimator (numpy, scipy, scikit-learn), evaluate, export, the plots (matplotlib), the
# command line (typer, rich), Ctrl-C and SIGTERM with worker processes (joblib) and the
# wheel (build).
#
#   bash tools/check-floors.sh          # about 3 minutes on 2 cores with a warm pip cache
#
# Binary wheels only (--only-binary): a floor without a wheel for this Python is no floor.
# pip's cache is its default one, so a second run installs from it. The venv lives outside
# the checkout (FLOORS_VENV, default $TMPDIR/revtool-venv-floors) and is made anew each run.
# Two tests are left out here, not skipped in the full suite:
#   - test_random_actions_never_leave_the_walls: 15-45 s of random driving, the same
#     pymunk calls as the rest of tests/test_sim.py;
#   - test_check_env_passes_for_every_registered_id: it fails on any warning, and matplotlib
#     before 3.10.7 calls pyparsing's camelCase names, which pyparsing >= 3.3 deprecates
#     (a DeprecationWarning, hidden by default; the plots are the same).
set -euo pipefail
cd "$(dirname "$0")/.."
python=${PYTHON:-python3.11}
venv=${FLOORS_VENV:-${TMPDIR:-/tmp}/revtool-venv-floors}
start=$SECONDS
echo "+ $python tools/floors.py --check constraints/floors.txt"
"$python" tools/floors.py --check constraints/floors.txt
rm -rf "$venv"
"$python" -m venv "$venv"
echo "+ $venv/bin/pip install --only-binary :all: -c constraints/floors.txt '.[test]'"
"$venv/bin/pip" install -q --only-binary :all: -c constraints/floors.txt ".[test]"
"$venv/bin/python" tools/floors.py --verify
echo "floors: installed in $((SECONDS - start)) s"
tests=(
    tests/test_dependency_floors.py
    tests/test_sim.py tests/test_gym.py tests/test_rmm_contact.py
    tests/test_mcap_log.py tests/test_cdr.py tests/test_collect.py tests/test_log_conventions.py
    tests/test_inspect.py tests/test_logs.py tests/test_logs_fast.py tests/test_logs_decode.py tests/test_hostile_inputs.py
    tests/test_hostile_outputs.py
    tests/test_logs_parallel.py tests/test_dask_paths.py
    tests/test_learn.py tests/test_reversibility_estimator.py tests/test_estimator_contract.py tests/test_evaluate_cli.py tests/test_export.py
    tests/test_plot_backend.py tests/test_cli_conventions.py tests/test_foundation.py tests/test_wheel.py
)
echo "+ $venv/bin/python -m pytest -q -m 'not slow' ${tests[*]} -k 'not ...'"
"$venv/bin/python" -m pytest -q -p no:cacheprovider -m "not slow" "${tests[@]}" \
    -k "not test_random_actions_never_leave_the_walls and not test_check_env_passes_for_every_registered_id"
echo "floors: passed in $((SECONDS - start)) s"
rm -rf "$venv"
