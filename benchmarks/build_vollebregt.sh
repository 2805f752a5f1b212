#!/usr/bin/env bash
# Build Vollebregt's CONTACT (github.com/eve70a/CONTACT, Apache-2.0) the way its makefile intends:
# the stand-alone executable with Intel MKL's DFTI FFTs (the FFT-preconditioned TangCG), -O3, here with
# gfortran and pip's MKL wheels, OpenMP off (MKL's sequential layer), for issue 26's 1-thread comparison.
#
#   benchmarks/build_vollebregt.sh SRC [BUILD]
#
# SRC: a source tree of the public repository, e.g. (the fetch tool gives a bare git dir; two large blobs,
# the user guide PDF and an example's data file, may be absent from the mirror and are not needed):
#     git --git-dir=/work/.mirror/eve70a+CONTACT/repo archive HEAD -- . ':!doc/user-guide.pdf' \
#         ':!examples/inflcf_r10_mx51.txt' | tar -x -C /tmp/contact-src
#   or   git clone https://github.com/eve70a/CONTACT /tmp/contact-src
# BUILD: where the copy is patched and built (default build/vollebregt in this repository, ignored by
# git). SRC is not modified. Needs gfortran (apt-get install -y gfortran when missing, as root) and pip.
# Writes BUILD/bin/contact_linux64 (the executable), BUILD/mkl (pip's MKL, static), BUILD/build.log.
# Verification: runs his shipped examples (VERIFY below) and compares the printed forces with his
# shipped .ref_out files, then this project's transient references (benchmarks/vollebregt_forces.py);
# exits non-zero when any differ. Timing: benchmarks/bench_vollebregt.py.
# Flags: his make_inc.linux's for the executable (FFOPTS_ALL's -O3, no CPU-specific target; FFOPTS_DEVELOP's
# -g -traceback as -g -fbacktrace);
# GF_EXTRA (environment) adds gfortran options, e.g. GF_EXTRA=-march=native (not his, not used here).
# JOBS=2: make -j2 on an idle machine (default -j1, niced).
# Tested with CONTACT revision 2707 (2025-07-23), gfortran 12.2, mkl-static 2026.2.0 with mkl-include 2026.2.2, Debian 12, x86-64.
set -euo pipefail

SRC=$(realpath "${1:?usage: $0 SRC [BUILD]}")
HERE=$(cd "$(dirname "$0")/.." && pwd)
BUILD=$(realpath -m "${2:-$HERE/build/vollebregt}")
LOG=$BUILD/build.log
VERIFY=${VERIFY:-"fastsim cattaneo carter2d spence35 bentall mbench_a22_left"}
JOBS=${JOBS:-1}

mkdir -p "$BUILD"
: > "$LOG"
exec > >(tee -a "$LOG") 2>&1
echo "== $(date -u +%FT%TZ) build of $SRC into $BUILD"

# --- compiler and MKL -------------------------------------------------------------------------------
if ! command -v gfortran > /dev/null; then
    apt-get install -y gfortran || { apt-get update && apt-get install -y gfortran; }
fi
gfortran --version | head -1
MKLROOT=$BUILD/mkl
if [ ! -f "$MKLROOT/lib/libmkl_core.a" ]; then
    # static libraries (.a) and the headers/Fortran modules of the DFTI interface, as his make_inc.linux links
    python3 -m pip install --no-deps --prefix "$MKLROOT" mkl-static mkl-include
fi
ls "$MKLROOT/lib/libmkl_core.a" "$MKLROOT/lib/libmkl_sequential.a" "$MKLROOT/lib/libmkl_gf_lp64.a"

# --- a patched copy of the source -------------------------------------------------------------------
rm -rf "$BUILD/src" "$BUILD/bin" "$BUILD/examples"
mkdir -p "$BUILD/bin"
cp -r "$SRC/src" "$BUILD/src"
cp -r "$SRC/examples" "$BUILD/examples"
cd "$BUILD/src"
echo "CONTACT $(grep -o 'Revision: [0-9]*' VERSION | head -1)"

# The fixes (one for this MKL, the others for gfortran), each with its reason:
# 1. DFTI strides: his descriptors set only the CCE-side strides and leave the real-side ones to MKL's
#    defaults (the lines are commented out in his source); with this MKL (2026.2) the FFT-preconditioned
#    CG then diverges (measured: NORM's "(r,z)= -0.38E+108" warnings, FN 2.8e13 N and NaN forces, every
#    verification below fails): set the real-side strides explicitly, his commented-out lines (same values).
sed -i -e 's/^\( *\)! *\(status = DftiSetValue(dfti_desc, DFTI_INPUT_STRIDES, *strides_spac)\)/\1\2/' \
       -e 's/^\( *\)! *\(status = DftiSetValue(dfti_back, DFTI_OUTPUT_STRIDES, *strides_spac)\)/\1\2/' \
       m_aijpj.f90
n=$(grep -c "^ *status = DftiSetValue(dfti_.*, DFTI_\(IN\|OUT\)PUT_STRIDES, *strides_spac)" m_aijpj.f90)
[ "$n" = 4 ] || { echo "fix 1: expected 4 stride lines in m_aijpj.f90, found $n (another CONTACT revision?)"; exit 1; }

# 2. make_inc.linux is written for ifort: the same options in gfortran's spelling (-fpp -> -cpp,
#    -module -> -J, -traceback -> -fbacktrace, OpenMP off), the gfortran MKL interface layer
#    (libmkl_gf_lp64 instead of libmkl_intel_lp64) with the sequential layer, and free-form lines
#    longer than 132 characters, which ifort accepts; __x86_64__, which ifort's fpp defines and gfortran's
#    -cpp does not (it only picks the "linux64" banner in VERSION).
cat > make_inc.gfortran <<'EOF'
P        = obj/$(PLATF)_$(TARGET)/
F90      = gfortran
OPENMP   =
MKLINC   = -DWITH_MKLFFT -I$(MKLROOT)/include
MKLDIR   = $(MKLROOT)/lib
MKLLIB   = -Wl,--start-group $(MKLDIR)/libmkl_gf_lp64.a $(MKLDIR)/libmkl_sequential.a $(MKLDIR)/libmkl_core.a -Wl,--end-group -lpthread -lm -ldl
LICINC   =
LICLIB   =
FFOPTS   = -DTARGET_$(TARGET) -I. $(MKLINC) -cpp -O3 $(OPENMP) -fPIC -J$(P) -g -fbacktrace -ffree-line-length-none -D__x86_64__ $(GF_EXTRA)
DLLOPT   = -shared
DLL_PATH = ../bin
STND_EXE = ../bin/contact_$(PLATF)
O        = o
CP       = cp
RM       = rm -f
EOF
sed -i 's/^include make_inc.linux/include make_inc.gfortran/' makefile
# 3. m_readline is compiled with ifort's -assume bscc (backslash escapes in strings): gfortran's
#    -fbackslash; and its object goes to $(P) like every other one (his rule writes it to $*.o).
sed -i -e 's/-assume bscc \$< -o \$\*\.o/-fbackslash $< -o $(P)m_readline.o/' makefile
grep -n "fbackslash" makefile

# 4. m_licensing: "function LicenseGetDebug" lacks its empty argument list (an ifort extension);
#    OPEN's dispose='delete' is a DEC extension: the test file is deleted by CLOSE(status='delete');
#    ScanFolder needs ifort's IFPORT module and is called nowhere: removed.
sed -i -e 's/^function LicenseGetDebug$/function LicenseGetDebug()/' -e "s/, dispose='delete'//" \
       -e "s/^\( *\)close(ltmp)$/\1close(ltmp, status='delete')/" \
       -e '/^subroutine ScanFolder/,/^end subroutine ScanFolder/d' -e '/public  *ScanFolder/d' m_licensing.f90
# 5. m_readline: the width-less edit descriptors '(i)' and '(l)' are ifort extensions: list-directed reads.
sed -i -e "s/fmt='(l)'/fmt=*/" -e "s/fmt='(i)'/fmt=*/" m_readline.f90
# 6. m_gridfunc declares strlen = 16 again, which it also use-associates from m_globals (same value).
sed -i -e '/^   private  strlen$/d' -e '/^   integer, *parameter :: strlen = *16$/d' m_gridfunc.f90
# 7. m_bspline_make compares logical arrays with .ne. (ifort extension): .neqv.
sed -i 's/\(mask([^)]*)\)\.ne\.\(mask([^)]*)\)/\1.neqv.\2/' m_bspline_make.f90
# 8. m_temperature: an associate name (row1st => igs%row1st) refers to another one of the same
#    ASSOCIATE (igs => outpt%igs), which gfortran rejects: the full path.
sed -i 's/row1st => igs%row1st,   rowlst => igs%rowlst,/row1st => outpt%igs%row1st, rowlst => outpt%igs%rowlst,/' \
       m_temperature.f90
# 9. integers used as logicals in IF (ifort extension): is_wheel (m_varprof), is_right (m_wr_output) are
#    0/1 flags (is_wheel -1 = unknown, true under ifort's odd-is-true rule, as .ne.0).
sed -i 's/^\( *\)if (is_wheel) then/\1if (is_wheel.ne.0) then/' m_varprof.f90
sed -i 's/^\( *\)if (is_right) then/\1if (is_right.ne.0) then/' m_wr_output.f90

mkdir -p obj/linux64_exe
echo "== make (nice -n 10, -j$JOBS)"
nice -n 10 make -j"$JOBS" PROD=exe_l64 MKLROOT="$MKLROOT"
ls -l "$BUILD/bin/contact_linux64"

# --- verification against his shipped outputs --------------------------------------------------------
echo "== verification: printed forces against his .ref_out"
cd "$BUILD/examples"
status=0
for ex in $VERIFY; do
    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 "$BUILD/bin/contact_linux64" 2 "$ex" > /dev/null 2>&1 || true
    python3 "$HERE/benchmarks/vollebregt_forces.py" "$ex.out" "$ex.ref_out" || status=1
done
# his shipped examples barely use module 3's transient TangCG, the issue's benchmark: this project's
# transient references (made by a build without MKL) through this executable, forces to 2e-6 of mu FN
echo "== verification: the project's transient references (tests/data/contact_vollebregt.json)"
(cd "$HERE" && OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 python3 benchmarks/vollebregt_forces.py --project \
    "$BUILD/bin/contact_linux64") || status=1
echo "== $(date -u +%FT%TZ) done, verification status $status"
exit $status
