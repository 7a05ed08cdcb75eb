//! Any text as a configuration file: a `Config` or a `ConfigError`, never a panic; an accepted
//! one's overrides, initial state and fitted list can be read back.
#![no_main]

use libfuzzer_sys::fuzz_target;
use neolung::config::Config;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(text) = std::str::from_utf8(bytes)
        && let Ok(c) = Config::parse("fuzz.toml", text)
    {
        assert!(c.overrides().is_ok());
        assert!(c.initial().is_ok());
        assert!(c.fitted().is_ok());
    }
});
