#!/usr/bin/env bash
# The main job with its defaults: set up ./.venv, then run the blind sweep-and-grasp with proprioceptive
# object recognition (paper Section V-D, Figs. 14-15) into ./out/blind_grasp/.
set -euo pipefail
source "$(dirname "$0")/_setup_venv.sh"
python -m experiments.blind_grasp "$@"
