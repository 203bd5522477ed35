# Source this file: provisions libtorch (once, cached outside the clone) and points torch-sys at it.
LIBTORCH="$("$(dirname "${BASH_SOURCE[0]}")/provision-libtorch.sh")"
export LIBTORCH
