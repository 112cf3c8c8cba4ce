//! Empty: this package holds noe's criterion benchmarks (`benches/`), kept apart from the
//! main package so that its tests do not build criterion.
