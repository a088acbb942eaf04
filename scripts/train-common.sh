# Sourced by the training scripts (not run). Sets $bin to a frozen copy of the release `policy`
# binary, so rebuilding the workspace while a long training runs cannot change the trainer, and
# exports MARQ_GIT_COMMIT for the model cards; a caller that froze one already passes it in
# MARQ_POLICY_BIN (and its MARQ_GIT_COMMIT). Training writes into models/ only with an explicit
# --out, which `seeded` names.
bin=${MARQ_POLICY_BIN:-}
if [ -z "$bin" ]; then
  cargo build --release -p policy
  bin=$(mktemp -d)/policy
  cp target/release/policy "$bin"
  MARQ_GIT_COMMIT=$(git rev-parse --short=12 HEAD)$(git diff --quiet HEAD -- . ':!models' || echo "-dirty")
  export MARQ_GIT_COMMIT
fi
# seeded NAME SEED: the model directory name of one seed (NAME for seed 0, NAME-seedN otherwise).
seeded() {
  if [ "$2" = 0 ]; then echo "$1"; else echo "$1-seed$2"; fi
}
