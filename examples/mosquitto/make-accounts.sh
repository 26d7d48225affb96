#!/bin/sh
# Create the broker accounts of fleetlight and N simulated AGVs:
#   ./make-accounts.sh DIR N [MANUFACTURER]
# writes DIR/passwd (mosquitto_passwd, one random password per account) and DIR/acl
# (the coordinator's block and one block per AGV, as in ./acl), and prints the
# passwords as "username password" lines on stdout (keep them safe).
set -eu
dir=$1
n=$2
maker=${3:-fleetlight-sim}
mkdir -p "$dir"
: > "$dir/passwd"
chmod 600 "$dir/passwd"
sed -n '/^user fleetlight$/,/^$/p' "$(dirname "$0")/acl" > "$dir/acl"
add() {
  pw=$(openssl rand -hex 16)
  mosquitto_passwd -b "$dir/passwd" "$1" "$pw"
  echo "$1 $pw"
}
add fleetlight
i=0
while [ "$i" -lt "$n" ]; do
  serial=$(printf 'r%03d' "$i")
  user="${maker}_${serial}"
  add "$user"
  {
    echo "user $user"
    for t in state connection factsheet visualization; do
      echo "topic write vda5050/v3/$maker/$serial/$t"
    done
    for t in instantActions order responses zoneSet; do
      echo "topic read vda5050/v3/$maker/$serial/$t"
    done
    echo
  } >> "$dir/acl"
  i=$((i + 1))
done
