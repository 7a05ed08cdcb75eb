//! Parameter estimation: the bounded Levenberg–Marquardt solver ([`lm`]).

pub mod lm;
