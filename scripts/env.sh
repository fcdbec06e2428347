# Sourced by the project's scripts: bootstraps libtorch and exports what `tch` needs to build.
# Keep these variables identical across scripts, or cargo rebuilds torch-sys (minutes).
hp_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
hp_venv="$(bash "$hp_root/scripts/bootstrap.sh" | tail -n 1)"
export PATH="$hp_venv/bin:$PATH"
export LIBTORCH_USE_PYTORCH=1
