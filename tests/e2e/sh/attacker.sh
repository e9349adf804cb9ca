#!/usr/bin/env bash
# Another account against a root run, as issue 24 describes it: in a mount
# namespace of its own, with fresh /tmp and /dev/shm, so that nothing of
# the host is touched. $1 is the vservo executable. Each case prints one
# line `CASE <name> rc=<exit code>` after the run's stderr, and the
# victim's content after each case, for the test to read.
set -u
# The build may itself live under /tmp, which the fresh /tmp hides: the
# executable is copied in through a descriptor opened before the mount.
exec 3< "$1"
mount -t tmpfs -o mode=1777 tmpfs /tmp
mount -t tmpfs -o mode=1777 tmpfs /dev/shm
mkdir -m 755 /tmp/bin
cat /proc/self/fd/3 > /tmp/bin/vservo
chmod 755 /tmp/bin/vservo
exec 3<&-
vservo=/tmp/bin/vservo
as_other() { setpriv --reuid=4712 --regid=4712 --clear-groups "$@"; }
as_victim() { setpriv --reuid=4713 --regid=4713 --clear-groups "$@"; }
mkdir -m 700 /tmp/vict
echo untouched > /tmp/vict/victim
run() {
    local name=$1; shift
    timeout -s KILL 60 "$@" run --scenario paper --maneuver-time 1 --instance e 2>&1
    echo "CASE $name rc=$?"
    echo "VICTIM $name $(cat /tmp/vict/victim)"
}

# 1. The lock of an instance through another account's link.
as_other sh -c 'mkdir -m777 /tmp/vservo-instances && ln -s /tmp/vict/victim /tmp/vservo-instances/e.lock'
run old-lock-link "$vservo"

# 2. The run folders of the next pids, with a link for the scenario.
for p in $(seq $(($$ + 1)) $(($$ + 300))); do
    as_other sh -c "mkdir -m777 /tmp/vservo-e-$p && ln -s /tmp/vict/victim /tmp/vservo-e-$p/scenario.toml" 2>/dev/null
done
run old-run-dirs "$vservo"

# 3. This account's own folder, made first by the other account.
rm -rf /tmp/vservo-0
as_other sh -c 'mkdir -m777 /tmp/vservo-0 && mkdir -m777 /tmp/vservo-0/instances && ln -s /tmp/vict/victim /tmp/vservo-0/instances/e.lock'
run foreign-own-dir "$vservo"

# 4. The same folder as a link to one of root's.
rm -rf /tmp/vservo-0
as_other ln -s /tmp/vict /tmp/vservo-0
run linked-own-dir "$vservo"

# 5. The same folder of root's, but open to everyone.
rm -f /tmp/vservo-0
mkdir -m 777 /tmp/vservo-0
run open-own-dir "$vservo"
rm -rf /tmp/vservo-0

# 6. iceoryx2's management segment. A first run makes it: owner-only.
run first "$vservo"
seg=$(ls /dev/shm | grep '^iox2u0_.*global_mgmt$')
echo "SEGMENT $seg $(stat -c %a /dev/shm/$seg)"
as_other sh -c ": > /dev/shm/$seg" 2>/dev/null
echo "TRUNCATE-OURS rc=$?"
# Made by the other account before the run: truncated, then 0xff-filled.
rm -f /dev/shm/$seg
as_other sh -c "umask 0; : > /dev/shm/$seg"
run foreign-truncated "$vservo"
rm -f /dev/shm/$seg
as_other sh -c "umask 0; head -c 16 /dev/zero | tr '\\0' '\\377' > /dev/shm/$seg"
run foreign-filled "$vservo"
# iceoryx2's default segment of every account, truncated: not this run's.
as_other sh -c "umask 0; : > /dev/shm/iox2_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt"
run default-truncated "$vservo"

# 7. An account that is not root cannot remove the other's segment: the
# run says so and ends, in bounded time.
chmod 755 /tmp/vict
as_victim "$vservo" run --scenario paper --maneuver-time 1 --instance v >/dev/null 2>&1
vseg=$(ls /dev/shm | grep '^iox2u4713_.*global_mgmt$')
rm -f /dev/shm/$vseg
as_other sh -c "umask 0; : > /dev/shm/$vseg"
start=$(date +%s%N)
timeout -s KILL 60 setpriv --reuid=4713 --regid=4713 --clear-groups "$vservo" run --scenario paper --maneuver-time 1 --instance v 2>&1
echo "CASE victim-foreign-segment rc=$? ms=$(( ($(date +%s%N) - start) / 1000000 ))"
