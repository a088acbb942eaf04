# Sourced by the training scripts (not run): sets $bin to a frozen copy of the release `policy`
# binary, so rebuilding the workspace while a long training runs cannot change the trainer, and
# exports MARQ_GIT_COMMIT for the model cards. A caller that froze one already passes it in
# MARQ_POLICY_BIN (and its MARQ_GIT_COMMIT).
bin=${MARQ_POLICY_BIN:-}
if [ -z "$bin" ]; then
  cargo build --release -p policy
  bin=$(mktemp -d)/policy
  cp target/release/policy "$bin"
  MARQ_GIT_COMMIT=$(git rev-parse --short=12 HEAD)$(git diff --quiet HEAD -- . ':!models' || echo "-dirty")
  export MARQ_GIT_COMMIT
fi
