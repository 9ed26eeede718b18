# Sourced by every experiments/gpu_*.sh script (some run several times into one $OUT):
# `write_card MODULE...` writes $OUT/card.txt once (the card's name, jax's and each named
# module's version, the commit) and leaves an existing one as it is.
write_card() {
  [ -e "$OUT/card.txt" ] && return 0
  nvidia-smi --query-gpu=name --format=csv,noheader > "$OUT/card.txt" 2>/dev/null || echo cpu > "$OUT/card.txt"
  python -c "import importlib, sys; print(' '.join(m + ' ' + importlib.import_module(m).__version__ for m in sys.argv[1:]))" \
    jax "$@" >> "$OUT/card.txt"
  git rev-parse --short HEAD >> "$OUT/card.txt" 2>/dev/null
}
