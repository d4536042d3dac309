#!/bin/sh
# The image's entrypoint: runs `calor "$@"` as the owner of the folder the
# command writes to, so that results on a bind mount belong to whoever owns
# the mount, and the daemon's state on the image's volume to the `calor` user.
#
# - Started as another user (`docker run --user UID:GID`, Kubernetes'
#   runAsUser): runs calor as that user, unchanged.
# - Started as root (the default): the folder is the value of the first of
#   --out, --state-dir, --batch-dir, --json on the command line (relative to
#   the working folder /var/lib/calor); its nearest existing ancestor's owner
#   runs calor. With none of them, `calor` (uid 10001) does.
#
#   mkdir -p out && docker run --rm -v "$PWD/out:/out" calor run SCENE --out /out/x
#       runs as out/'s owner: the result is yours;
#   docker run --rm -v "$PWD/out:/out" calor run SCENE --out /out/x
#       (no out/ yet: Docker creates it, owned by root) runs as root;
#   docker run -d -v calor-state:/var/lib/calor calor
#       serves as `calor`, which owns the volume.
set -eu
if [ "$(id -u)" != 0 ]; then
  exec /usr/local/bin/calor "$@"
fi
target="" prev=""
for a in "$@"; do
  if [ -z "$target" ]; then
    case "$prev" in --out | --state-dir | --batch-dir | --json) target=$a ;; esac
    case "$a" in --out=* | --state-dir=* | --batch-dir=* | --json=*) target=${a#*=} ;; esac
  fi
  prev=$a
done
owner=10001:10001
if [ -n "$target" ]; then
  case "$target" in /*) ;; *) target="$PWD/$target" ;; esac
  while [ ! -e "$target" ]; do target=$(dirname -- "$target"); done
  owner=$(stat -c '%u:%g' -- "$target")
fi
exec setpriv --reuid="${owner%:*}" --regid="${owner#*:}" --clear-groups -- /usr/local/bin/calor "$@"
