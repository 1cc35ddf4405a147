# Sourced by run_demo.sh: unless ROS_DOMAIN_ID is set, take the first of 101-200 whose lock file
# this shell gets, and hold the lock (fd 9, inherited by the commands it starts) until it ends.
# The tests lock 11-100 in the same directory (test/conftest.py, fcntl.flock: the same locks).
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  _lock_dir="${TMPDIR:-/tmp}/suture_planner_test_domains"
  mkdir -p "$_lock_dir"
  for _offset in $(seq 0 99); do
    _id=$((101 + ($$ + _offset) % 100))
    exec 9>"$_lock_dir/$_id.lock"
    if flock -n 9; then
      export ROS_DOMAIN_ID=$_id
      break
    fi
    exec 9>&-
  done
  if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    echo "run_demo: no free ROS_DOMAIN_ID in 101-200 (all locked in $_lock_dir)" >&2
    exit 1
  fi
  unset _lock_dir _offset _id
fi
