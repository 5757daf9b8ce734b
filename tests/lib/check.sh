# Shared by the shell test scripts (source it): a temporary folder $work removed on exit, and
# `check NAME COMMAND...`, which counts COMMAND's success into $passed / $failed and names a
# failure. A script ends with `finish`: the closing "N passed, N failed" line and its status.
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
passed=0
failed=0
check() {  # check NAME COMMAND...
  local name="$1"
  shift
  if "$@"; then passed=$((passed + 1)); else failed=$((failed + 1)); echo "FAILED: $name"; fi
}
finish() {
  echo "$passed passed, $failed failed"
  [ "$failed" -eq 0 ]
}
