//! History ring order, neighbour-table capacity and ageing, message encoding.

use firmware::history::History;
use firmware::message::{message_crc, KiloMessage, Payload, MESSAGE_LEN};
use firmware::neighbours::NeighbourTable;

#[test]
fn history_reads_oldest_first_and_starts_at_zero() {
    let mut h = History::<12>::new(2, 3).unwrap();
    let flat = |h: &History<12>| {
        let mut v = vec![0i8; h.len()];
        h.copy_to(&mut v);
        v
    };
    assert_eq!(flat(&h), vec![0; 6]);
    h.push(&[1, 1]);
    assert_eq!(flat(&h), vec![0, 0, 0, 0, 1, 1]);
    h.push(&[2, 2]);
    h.push(&[3, 3]);
    assert_eq!(flat(&h), vec![1, 1, 2, 2, 3, 3]);
    h.push(&[4, 4]);
    assert_eq!(flat(&h), vec![2, 2, 3, 3, 4, 4]);
    assert_eq!(h.newest(), &[4, 4]);
    let (a, b) = h.as_slices();
    assert_eq!([a, b].concat(), vec![2, 2, 3, 3, 4, 4]);
    h.push(&[9]); // short frames are zero-padded
    assert_eq!(h.newest(), &[9, 0]);
}

#[test]
fn history_refuses_more_than_its_capacity() {
    assert!(History::<10>::new(6, 2).is_err());
    assert!(History::<10>::new(0, 2).is_err());
    assert!(History::<12>::new(6, 2).is_ok());
}

#[test]
fn full_table_drops_the_stalest_entry() {
    let mut t = NeighbourTable::<3>::new();
    t.record(1, 40, 0, 10);
    t.record(2, 41, 0, 5); // stalest
    t.record(3, 42, 0, 12);
    t.record(4, 43, 0, 20);
    let mut ids: Vec<u16> = t.iter().map(|n| n.id).collect();
    ids.sort();
    assert_eq!(ids, vec![1, 3, 4]);
    t.record(1, 50, 0, 21); // update in place, no eviction
    assert_eq!(t.len(), 3);
    assert_eq!(t.iter().find(|n| n.id == 1).unwrap().distance_mm, 50);
}

#[test]
fn entries_age_out_across_tick_wraparound() {
    let mut t = NeighbourTable::<4>::new();
    t.record(1, 40, 0, u32::MAX - 5);
    t.record(2, 40, 0, 100);
    t.expire(10, 48); // 16 ticks after the wrap for id 1; id 2 is "in the future" = very old
    let ids: Vec<u16> = t.iter().map(|n| n.id).collect();
    assert_eq!(ids, vec![1]);
    t.expire(60, 48);
    assert!(t.is_empty());
}

/// avr-libc's `_crc_ccitt_update`, written out as its documentation gives it.
fn crc_ccitt_update(mut crc: u16, data: u8) -> u16 {
    let mut d = data ^ (crc as u8);
    d ^= d << 4;
    crc = ((d as u16) << 8 | (crc >> 8)) ^ ((d >> 4) as u16) ^ ((d as u16) << 3);
    crc
}

#[test]
fn message_crc_is_kilolibs() {
    let msg = KiloMessage::encode(Payload {
        sender: 0x1234,
        flags: 3,
    });
    let want = msg.0[..10]
        .iter()
        .fold(0xFFFF, |c, &b| crc_ccitt_update(c, b));
    assert_eq!(message_crc(&msg.0), want);
    let crate_crc = crc::Crc::<u16>::new(&crc::CRC_16_MCRF4XX).checksum(&msg.0[..10]);
    assert_eq!(message_crc(&msg.0), crate_crc);
    assert_eq!(u16::from_le_bytes([msg.0[10], msg.0[11]]), want);
}

#[test]
fn every_corrupted_message_is_dropped() {
    let msg = KiloMessage::encode(Payload {
        sender: 7,
        flags: 1,
    });
    assert_eq!(
        msg.decode(),
        Some(Payload {
            sender: 7,
            flags: 1
        })
    );
    for bit in 0..MESSAGE_LEN * 8 {
        let mut bad = msg;
        bad.0[bit / 8] ^= 1 << (bit % 8);
        assert_eq!(bad.decode(), None, "bit {bit} flip accepted");
    }
}
