//! Property tests of the RTDE packet parser (the CI fuzz target): arbitrary bytes never panic,
//! and every packet the encoder makes parses back to itself.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

use proptest::prelude::*;
use sadp_ur5e::fields::{FieldType, Value};
use sadp_ur5e::protocol::{Direction, Packet, unpack};

/// 4000 cases per target in `make test`; `PROPTEST_CASES` (e.g. `make fuzz`'s million) wins.
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(4000)
}

fn dir() -> impl Strategy<Value = Direction> {
    prop_oneof![
        Just(Direction::ToController),
        Just(Direction::FromController)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(d in dir(), bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let mut rest = &bytes[..];
        // Parse as a stream: each packet consumes at least its 3-byte header.
        while let Ok(Some((_, _, used))) = Packet::parse(d, rest) {
            prop_assert!(used >= 3 && used <= rest.len());
            rest = &rest[used..];
        }
        let _ = Packet::read_from(d, &mut &bytes[..]);
    }

    #[test]
    fn framed_bodies_of_every_type_never_panic(
        d in dir(),
        ty in prop_oneof![Just(b'V'), Just(b'v'), Just(b'M'), Just(b'U'), Just(b'O'), Just(b'I'),
                          Just(b'S'), Just(b'P'), any::<u8>()],
        body in proptest::collection::vec(any::<u8>(), 0..120),
    ) {
        let mut bytes = ((body.len() + 3) as u16).to_be_bytes().to_vec();
        bytes.push(ty);
        bytes.extend_from_slice(&body);
        let _ = Packet::parse(d, &bytes);
    }

    #[test]
    fn data_payloads_unpack_or_refuse(
        types in proptest::collection::vec(0usize..10, 0..8),
        payload in proptest::collection::vec(any::<u8>(), 0..200),
    ) {
        let all = [FieldType::Bool, FieldType::Uint8, FieldType::Uint32, FieldType::Uint64,
            FieldType::Int32, FieldType::Double, FieldType::Vector3d, FieldType::Vector6d,
            FieldType::Vector6Int32, FieldType::Vector6Uint32];
        let types: Vec<FieldType> = types.into_iter().map(|i| all[i]).collect();
        let expected: usize = types.iter().map(|t| t.size()).sum();
        match unpack(&types, &payload) {
            Ok(v) => { prop_assert_eq!(payload.len(), expected); prop_assert_eq!(v.len(), types.len()); }
            Err(_) => prop_assert_ne!(payload.len(), expected),
        }
    }

    #[test]
    fn encoded_requests_round_trip(
        freq in 1.0f64..500.0,
        names in proptest::collection::vec("[a-z_]{1,12}", 1..6),
        id in any::<u8>(),
        vals in proptest::collection::vec(any::<i32>(), 0..5),
    ) {
        let p = Packet::SetupOutputs { frequency: freq, names: names.clone() };
        let bytes = p.encode().unwrap();
        let (back, _, used) = Packet::parse(Direction::ToController, &bytes).unwrap().unwrap();
        prop_assert_eq!(used, bytes.len());
        prop_assert_eq!(back, p);
        let values: Vec<Value> = vals.iter().map(|v| Value::Int32(*v)).collect();
        let payload = sadp_ur5e::protocol::pack(&values);
        let p = Packet::Data { recipe_id: id, payload };
        let bytes = p.encode().unwrap();
        let (back, _, _) = Packet::parse(Direction::FromController, &bytes).unwrap().unwrap();
        prop_assert_eq!(back, p);
    }
}
