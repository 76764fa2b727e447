//! Arbitrary bytes into the FlightGear MP decoder: a value or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = aar_hil::flightgear::mp::decode(data);
});
