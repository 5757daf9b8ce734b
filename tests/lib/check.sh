# Shared by the shell test scripts (source it): a temporary folder $work removed on exit, and
# `check NAME COMMAND...`, which counts COMMAND's success into $passed / $failed and names a
# failure, and `expect_error` for the CLI's one-line errors. A script ends with `finish`: the
# closing "N passed, N failed" line and its status.
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
passed=0
failed=0
check() {  # check NAME COMMAND...
  local name="$1"
  shift
  if "$@"; then passed=$((passed + 1)); else failed=$((failed + 1)); echo "FAILED: $name"; fi
}
expect_error() {  # expect_error "message substring" ARGS...: `$fringe -q ARGS` fails with exit
  # code 2 and one line of stderr containing the substring (set $fringe before calling).
  local want="$1"
  shift
  local err rc
  err=$("$fringe" -q "$@" 2>&1 >/dev/null)
  rc=$?
  [ "$rc" -eq 2 ] || { echo "exit $rc (expected 2) for: $*"; return 1; }
  [ "$(printf '%s\n' "$err" | wc -l)" -eq 1 ] || { echo "more than one line: $err"; return 1; }
  printf '%s' "$err" | grep -qF -- "$want" || { echo "message \"$err\" lacks \"$want\""; return 1; }
}
finish() {
  echo "$passed passed, $failed failed"
  [ "$failed" -eq 0 ]
}
