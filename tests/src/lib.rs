//! End-to-end test harness for marq: helpers that start the real `sim` and `autopilot` binaries on
//! free loopback ports. The tests themselves live in `tests/tests/*.rs` and `tests/python/`.
