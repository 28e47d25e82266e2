#!/usr/bin/env bash
# Sets everything up, then runs the whole test suite. Extra arguments go to pytest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/bootstrap.sh"
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
cd "$root"
exec python -m pytest -q -p no:cacheprovider test "$@"
