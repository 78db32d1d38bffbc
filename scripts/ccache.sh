# Sourced by the build scripts (build.sh, test.sh, test_python.sh, sanitize.sh): the
# compiler cache. With ccache installed (scripts/setup.sh installs it) every configure
# gets "${vcmap_launcher[@]}", the CMake flags that compile through ccache, with the
# cache in ./.ccache (unless CCACHE_DIR is set) and paths hashed relative to the
# checkout (CCACHE_BASEDIR), so that the MPI tree (./build-mpi) takes the sources it
# compiles exactly as the Release tree does (core/, the paper robot) from the cache:
# README, "Tests and CI stages". VCMAP_CCACHE=0 turns it off.
vcmap_launcher=()
if [ "${VCMAP_CCACHE:-1}" = "1" ] && command -v ccache >/dev/null 2>&1; then
  export CCACHE_DIR="${CCACHE_DIR:-$PWD/.ccache}"
  export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}"
  vcmap_launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
else
  # Off or not installed: clear a launcher that an earlier configure of the same tree
  # cached (a tree configured with ccache would not build once it is gone).
  vcmap_launcher=(-UCMAKE_CXX_COMPILER_LAUNCHER -UCMAKE_C_COMPILER_LAUNCHER)
fi
