#!/bin/sh
# Rerun PST 3.0's svm_mgen on the pssynth versions of the PSTess data (README.md).
# usage: tools/pst_reference/run.sh PSTESS_CHECKOUT OUT_DIR
set -e
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$1" && pwd); out=$(mkdir -p "$2" && cd "$2" && pwd)
pst=$(mktemp -d)
cp -r "$src/pstess/archive_pstV3p0/." "$pst/"
# PST 3.0's exc_st3 multiplies machine vectors with '*' where '.*' is meant in its
# field-current update (lines 330-363): with more than one ST3 unit it stops with
# "nonconformant arguments". The one-character fix, nothing else:
sed -i '325,365s/^\( *\)\*\([a-z(]\)/\1.*\2/' "$pst/exc_st3.m"
[ "$(sed -n '325,365p' "$pst/exc_st3.m" | grep -c '^ *\.\*')" = 13 ] || { echo "exc_st3 patch failed"; exit 1; }
run() {   # run NAME DATAFILE [VAR=1 ...]: one svm_mgen run, NAME.csv and NAME.log
  name=$1 dfile=$2; shift 2
  work=$(mktemp -d)    # svm_mgen saves sim_fle in the working directory (called by
                       # name, not through run(), which would cd to the script's one)
  (cd "$work" && env PST_DIR="$pst" PST_DFILE="$dfile" PST_OUT="$out/$name.csv" "$@" \
      octave --no-gui --norc --quiet \
      --eval "addpath('$src/data', '$here'); run_svm_mgen" > "$out/$name.log" 2>&1)
  rm -rf "$work"
  [ -s "$out/$name.csv" ] || { echo "$name: no output, see $out/$name.log"; exit 1; }
}
run ieee68_nosat d_ieee68_pssynth PST_NOSAT=1          # the reference: same model
run ieee68_sat d_ieee68_pssynth                        # PST 3.0's saturation on
run ieee39_nosat d_ieee39_pssynth PST_NOSAT=1          # ST3 as PST has it
run ieee39_nosat_smpexc d_ieee39_pssynth PST_NOSAT=1 PST_SMPEXC=1   # the reference
run ieee39_nosat_filexl d_ieee39_pssynth PST_NOSAT=1 PST_SMPEXC=1 PST_FILEXL=1  # file's x_l
run ieee39_nosat_filexq d_ieee39_pssynth PST_NOSAT=1 PST_SMPEXC=1 PST_FILEXQ=1  # file's G10 x'_q
run ieee39_sat d_ieee39_pssynth PST_SMPEXC=1           # PST 3.0's saturation on
rm -rf "$pst"
