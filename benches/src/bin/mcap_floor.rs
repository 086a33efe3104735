//! The floor of `wsnav-cli run`: decompress and visit every message of an MCAP file with the
//! mcap crate alone ([`wsnav_benches::mcap_floor`]).
//! `cargo run --release -p wsnav-benches --bin mcap_floor -- FILE.mcap`

fn main() {
    let path = std::env::args().nth(1).expect("usage: mcap_floor FILE.mcap");
    let v = wsnav_benches::mcap_floor(path.as_ref()).unwrap_or_else(|e| panic!("{path}: {e}"));
    println!("{} messages, {} bytes (checksum {})", v.messages, v.bytes, v.checksum);
}
