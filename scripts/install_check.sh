#!/usr/bin/env bash
# The C++ package as a user gets it (issue 23): copy the checkout's files, build and install the library
# alone (Release, tests off, -j2) into a prefix, delete the copy and its build, move the prefix, then
# build examples/cpp from a separate CMake project with only CMAKE_PREFIX_PATH pointing at the moved
# prefix, and check
#   - the consumer's configure prints no warning (the package exports only what consumers need),
#   - nothing installed names the source copy or the original prefix (relocatable, no source paths),
#   - the example's output equals the in-tree example's (build/python, from scripts/setup.sh) exactly,
#   - HandModel::barrett() works with SQGRASP_HANDS_DIR pointing nowhere, the override is used when it
#     holds a different barrett.json, and default_hands_dir() finds the moved prefix's hand files.
# Run by scripts/test.sh after ctest:  bash scripts/install_check.sh [in-tree example binary]
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
export PATH="$ROOT/.venv/bin:$PATH"  # cmake and ninja from scripts/setup.sh
REF=${1:-build/python/examples/cpp/sqgrasp_example}
if [ ! -x "$REF" ]; then
  echo "install_check: the in-tree example $REF is missing: run scripts/setup.sh (it builds it with the ctest units)" >&2
  exit 1
fi
GEN=(); command -v ninja >/dev/null 2>&1 && GEN=(-G Ninja)
WORK=$(mktemp -d "${TMPDIR:-/tmp}/sqgrasp-install-check.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
fail() { echo "install_check: FAILED: $*" >&2; exit 1; }
secs() { date +%s.%N; }
took() { awk -v a="$1" -v b="$(secs)" 'BEGIN { printf "%.1f s", b - a }'; }

t0=$(secs)
# The files of this checkout that git knows or would commit (tracked and untracked-not-ignored), so
# the check sees uncommitted work too but no build outputs.
mkdir "$WORK/src"
git ls-files -z --cached --others --exclude-standard | while IFS= read -r -d '' f; do
  if [ -e "$f" ]; then printf '%s\0' "$f"; fi  # skip files deleted but not yet committed
done | tar --null -T - -cf - | tar -xf - -C "$WORK/src"

t=$(secs)
cmake -S "$WORK/src" -B "$WORK/src/build" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release -DSQGRASP_BUILD_TESTS=OFF \
  -DSQGRASP_BUILD_PYTHON=OFF -DCMAKE_INSTALL_PREFIX="$WORK/prefix" -Wno-dev >"$WORK/lib-configure.log" 2>&1 \
  || { cat "$WORK/lib-configure.log"; fail "configuring the library"; }
cmake --build "$WORK/src/build" -j2 >"$WORK/lib-build.log" 2>&1 || { tail -50 "$WORK/lib-build.log"; fail "building the library"; }
cmake --install "$WORK/src/build" >/dev/null
echo "install_check: library configured, built and installed in $(took "$t")"

# Only the example goes on; the source copy and its build go away, and the prefix moves.
cp -r "$WORK/src/examples/cpp" "$WORK/example"
rm -rf "$WORK/src"
mkdir "$WORK/moved"
mv "$WORK/prefix" "$WORK/moved/prefix"
PREFIX="$WORK/moved/prefix"
if grep -rlF -e "$WORK/src" -e "$WORK/prefix" "$PREFIX"; then
  fail "the installed files above name the source copy or the install prefix (not relocatable)"
fi

t=$(secs)
cmake -S "$WORK/example" -B "$WORK/example-build" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$PREFIX" >"$WORK/example-configure.log" 2>&1 \
  || { cat "$WORK/example-configure.log"; fail "configuring the example against the moved prefix"; }
if grep -q "Warning" "$WORK/example-configure.log"; then
  cat "$WORK/example-configure.log"; fail "the consumer's configure printed warnings"
fi
cmake --build "$WORK/example-build" -j2 >"$WORK/example-build.log" 2>&1 || { cat "$WORK/example-build.log"; fail "building the example"; }
echo "install_check: example configured and built against the moved prefix in $(took "$t")"
EXAMPLE="$WORK/example-build/sqgrasp_example"

# The example against the in-tree build: the same hand, grasp and numbers, to the last digit.
want=$(env -u SQGRASP_HANDS_DIR "$REF")
got=$(env -u SQGRASP_HANDS_DIR "$EXAMPLE")
[ "$got" = "$want" ] || { diff <(echo "$want") <(echo "$got") || true; fail "installed example output differs from the in-tree example's"; }
grep -qx "status: ok" <<<"$got" || fail "the example's grasp is not ok: $got"
nowhere=$(SQGRASP_HANDS_DIR="$WORK/nonexistent" "$EXAMPLE")
[ "$nowhere" = "$want" ] || fail "with SQGRASP_HANDS_DIR pointing nowhere the output changed: $nowhere"

# A different hand through the override: renamed, and distal links of plastic (mu 0.2) not rubber.
mkdir "$WORK/hands"
sed -e 's/"name": "barrett"/"name": "barrett-plastic"/' -e 's/"rubber"/"plastic"/g' \
  "$ROOT/python/sqgrasp/data/hands/barrett.json" >"$WORK/hands/barrett.json"
other=$(SQGRASP_HANDS_DIR="$WORK/hands" "$EXAMPLE")
grep -qxF "hand: barrett-plastic ($WORK/hands/barrett.json)" <<<"$other" || fail "the override was not used: $other"
if grep -q "mu 1$" <<<"$other"; then fail "the override hand still has rubber contacts: $other"; fi

# default_hands_dir() from the moved install finds its own share/sqgrasp/hands.
mkdir "$WORK/probe"
cat >"$WORK/probe/CMakeLists.txt" <<'EOF'
cmake_minimum_required(VERSION 3.18)
project(sqgrasp_probe LANGUAGES CXX)
find_package(sqgrasp 0.1 REQUIRED)
add_executable(probe probe.cpp)
target_link_libraries(probe PRIVATE sqgrasp::core)
EOF
cat >"$WORK/probe/probe.cpp" <<'EOF'
#include <sqgrasp/hand.hpp>
#include <cstdio>
int main() { std::printf("%s\n", sqgrasp::HandModel::default_hands_dir().c_str()); }
EOF
cmake -S "$WORK/probe" -B "$WORK/probe-build" "${GEN[@]}" -DCMAKE_PREFIX_PATH="$PREFIX" >/dev/null 2>&1 \
  && cmake --build "$WORK/probe-build" >/dev/null 2>&1 || fail "building the default_hands_dir probe"
dir=$(env -u SQGRASP_HANDS_DIR "$WORK/probe-build/probe") || fail "default_hands_dir() failed in the moved prefix"
[ "$(realpath "$dir")" = "$(realpath "$PREFIX/share/sqgrasp/hands")" ] || fail "default_hands_dir() = $dir, want $PREFIX/share/sqgrasp/hands"

echo "install_check: ok ($(took "$t0") in all): installed, moved, built from a separate project; quality $(sed -n 's/^quality (L1 epsilon): //p' <<<"$got") as in-tree"
