# Sourced by tools/test.sh and tools/demo.sh: builds go through ccache when it is installed
# (tools/install-deps.sh installs it), so a rebuild of sources already compiled on this
# machine (a fresh clone of a commit built before, CI's four trees after a local run) takes
# seconds instead of minutes. Paths are taken relative to the clone (CCACHE_BASEDIR, and
# the build directory left out of the hash), so a clone at any path hits the same entries.
# TELEMENTOR_NO_CCACHE=1 builds without it; an existing build tree keeps what it was
# configured with.
if [ -z "${TELEMENTOR_NO_CCACHE:-}" ] && command -v ccache >/dev/null; then
  export CMAKE_CXX_COMPILER_LAUNCHER=ccache CMAKE_C_COMPILER_LAUNCHER=ccache
  export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=true
fi
