#!/bin/sh
# The NUC answers robot-link addresses only on the robot link ("strong host" for that subnet):
# Linux otherwise accepts a packet for any of its addresses on any interface, so a host on
# the farm network with a route to the robot link would reach the DDS ports (the two-host
# test shows it). iproute2 only: move the local table's rule down, put a prohibit rule above.
#   usage: mario-robot-net.sh FARM_IFACE ROBOT_LINK_SUBNET    e.g. enp2s0 10.42.0.0/24
set -eu
farm="$1"; link="$2"
ip rule add pref 100 lookup local 2>/dev/null || true
ip rule del pref 0 lookup local 2>/dev/null || true
ip rule add pref 50 iif "$farm" to "$link" prohibit 2>/dev/null || true
ip rule show
