//! Property tests of the v1 decoder: arbitrary bytes never panic, valid messages round-trip
//! exactly, and any single-byte corruption or truncation of a valid message is either decoded
//! into *some* message or rejected with an error, never a panic.

use proptest::prelude::*;
use vpp_bridge::codec::{Data, DecodeError, Kind, Message, VERSION};

fn data_and_shape() -> impl Strategy<Value = (Vec<u32>, Data)> {
    let shape = prop::collection::vec(0u32..4, 0..3);
    shape.prop_flat_map(|shape| {
        let n: usize = shape.iter().map(|&d| d as usize).product();
        let s = shape.clone();
        prop_oneof![
            prop::collection::vec(any::<f32>(), n).prop_map(Data::F32),
            prop::collection::vec(any::<f64>(), n).prop_map(Data::F64),
            prop::collection::vec(any::<u8>(), n).prop_map(Data::U8),
            prop::collection::vec(any::<u32>(), n).prop_map(Data::U32),
            prop::collection::vec(any::<u64>(), n).prop_map(Data::U64),
            prop::collection::vec(any::<i64>(), n).prop_map(Data::I64),
        ]
        .prop_map(move |d| (s.clone(), d))
    })
}

fn message() -> impl Strategy<Value = Message> {
    let field = (
        "[a-z_][a-z0-9_]{0,20}",
        data_and_shape(),
        any::<bool>(),
        ".{0,12}",
    );
    (
        prop::sample::select(Kind::ALL.to_vec()),
        any::<u64>(),
        prop::collection::vec(field, 0..6),
    )
        .prop_map(|(kind, seq, fields)| {
            let mut m = Message::new(kind, seq);
            for (name, (shape, data), text, s) in fields {
                if text {
                    m = m.with_str(&name, s);
                } else {
                    m.push(&name, shape, data);
                }
            }
            m
        })
}

/// Bitwise equality (NaN payloads included).
fn same(a: &Message, b: &Message) -> bool {
    a.kind == b.kind
        && a.seq == b.seq
        && a.fields.len() == b.fields.len()
        && a.fields.iter().zip(&b.fields).all(|(x, y)| {
            x.name == y.name
                && x.shape == y.shape
                && match (&x.data, &y.data) {
                    (Data::F32(p), Data::F32(q)) => p
                        .iter()
                        .map(|v| v.to_bits())
                        .eq(q.iter().map(|v| v.to_bits())),
                    (Data::F64(p), Data::F64(q)) => p
                        .iter()
                        .map(|v| v.to_bits())
                        .eq(q.iter().map(|v| v.to_bits())),
                    (p, q) => p == q,
                }
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        let _ = Message::decode(&bytes);
    }

    #[test]
    fn arbitrary_bytes_after_a_valid_header_never_panic(
        kind in prop::sample::select(Kind::ALL.to_vec()),
        tail in prop::collection::vec(any::<u8>(), 0..256),
    ) {
        let mut b = Message::new(kind, 7).encode().unwrap();
        b.truncate(16);
        b.extend_from_slice(&tail);
        let _ = Message::decode(&b);
    }

    #[test]
    fn valid_messages_round_trip(m in message()) {
        let bytes = m.encode().unwrap();
        let d = Message::decode(&bytes).unwrap();
        prop_assert!(same(&m, &d), "{m:?} != {d:?}");
    }

    #[test]
    fn corrupted_messages_never_panic(m in message(), at in any::<prop::sample::Index>(), byte in any::<u8>()) {
        let mut bytes = m.encode().unwrap();
        let i = at.index(bytes.len());
        bytes[i] = byte;
        let _ = Message::decode(&bytes);
    }

    #[test]
    fn truncated_messages_are_errors(m in message(), at in any::<prop::sample::Index>()) {
        let bytes = m.encode().unwrap();
        let n = at.index(bytes.len());
        prop_assert!(Message::decode(&bytes[..n]).is_err());
    }

    #[test]
    fn other_versions_are_version_errors(m in message(), v in any::<u8>()) {
        prop_assume!(v != VERSION);
        let mut bytes = m.encode().unwrap();
        bytes[4] = v;
        prop_assert_eq!(Message::decode(&bytes), Err(DecodeError::Version { got: v }));
    }
}
