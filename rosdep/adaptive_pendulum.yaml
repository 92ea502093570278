# rosdep keys this package needs that ros/rosdistro does not define yet (checked against rosdistro's
# rosdep/base.yaml and rosdep/python.yaml, commit 8468e88, 2026-08-22: no dask or distributed key).
# Named like rosdistro's keys for Debian/Ubuntu packages; add this file as a rosdep source:
#   echo "yaml file://$PWD/src/adaptive_pendulum/rosdep/adaptive_pendulum.yaml" \
#     | sudo tee /etc/ros/rosdep/sources.list.d/50-adaptive-pendulum.list && rosdep update
python3-dask:
  debian: [python3-dask]
  fedora: [python3-dask]
  ubuntu: [python3-dask]
  osx:
    pip:
      packages: [dask]
python3-distributed:
  debian: [python3-distributed]
  fedora: [python3-distributed]
  ubuntu: [python3-distributed]
  osx:
    pip:
      packages: [distributed]
