use super::*;

fn image(n: usize) -> Vec<u8> {
    (0..n).map(|i| (i * 37 % 251) as u8).collect()
}

/// Every line parses with a valid checksum (the `ihex` reader checks it).
fn records(text: &str) -> Vec<Record> {
    Reader::new(text)
        .collect::<Result<Vec<_>, _>>()
        .expect("every record is valid")
}

#[test]
fn the_image_hex_parses_back_at_the_policy_address() {
    let img = image(1000);
    let text = image_hex(&img).unwrap();
    let recs = records(&text);
    assert_eq!(recs.last(), Some(&Record::EndOfFile));
    let Record::Data { offset, value } = &recs[0] else {
        panic!("first record is data: {:?}", recs[0]);
    };
    assert_eq!(*offset as u32, KILOBOT_POLICY_ADDR);
    assert_eq!(*offset, 0x4800);
    assert_eq!(value.len(), RECORD_LEN);
    let data = recs.iter().filter(|r| matches!(r, Record::Data { .. }));
    assert_eq!(data.count(), 1000usize.div_ceil(RECORD_LEN));
    let m = Memory::parse(&text).unwrap();
    assert_eq!(m.bytes.len(), img.len());
    assert_eq!(m.run_from(0x4800, usize::MAX), img);
    // Hand-checked checksum of the first record: two's complement of the byte sum.
    let first = text.lines().next().unwrap();
    let bytes: Vec<u8> = (1..first.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&first[i..i + 2], 16).unwrap())
        .collect();
    assert_eq!(bytes.iter().fold(0u8, |s, &b| s.wrapping_add(b)), 0);
}

#[test]
fn images_larger_than_the_region_are_refused() {
    let cap = KILOBOT_POLICY_CAPACITY as usize;
    assert!(image_hex(&image(cap)).is_ok());
    let e = image_hex(&image(cap + 1)).unwrap_err();
    assert_eq!(e, HexError::TooLarge { bytes: cap + 1 });
    assert!(e.to_string().contains("policy region"), "{e}");
    assert!(combine(":00000001FF\n", &image(cap + 1)).is_err());
}

#[test]
fn firmware_and_policy_merge_and_overlap_is_refused() {
    let mut fw = Memory::default();
    fw.insert(0, &image(300));
    let fw_hex = fw.to_hex();
    let img = image(200);
    let merged = Memory::parse(&combine(&fw_hex, &img).unwrap()).unwrap();
    assert_eq!(merged.run_from(0, usize::MAX), image(300));
    assert_eq!(merged.run_from(KILOBOT_POLICY_ADDR, usize::MAX), img);
    assert_eq!(merged.bytes.len(), 500);

    let mut bad = Memory::default();
    bad.insert(KILOBOT_POLICY_ADDR - 4, &image(10));
    let e = combine(&bad.to_hex(), &img).unwrap_err();
    assert_eq!(
        e,
        HexError::Overlap {
            first: KILOBOT_POLICY_ADDR,
            last: KILOBOT_POLICY_ADDR + 5
        }
    );
    assert!(e.to_string().contains("0x4800"), "{e}");
}

#[test]
fn a_corrupted_record_is_refused_with_its_line() {
    let mut text = image_hex(&image(40)).unwrap();
    // Flip one data digit of the second record: its checksum no longer matches.
    let second = text.find('\n').unwrap() + 10;
    let c = text.as_bytes()[second];
    text.replace_range(second..=second, if c == b'0' { "1" } else { "0" });
    match Memory::parse(&text) {
        Err(HexError::Record { line: 2, .. }) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn addresses_above_64k_get_an_extended_linear_record() {
    let mut m = Memory::default();
    m.insert(0xFFF8, &image(16));
    let text = m.to_hex();
    assert!(records(&text).contains(&Record::ExtendedLinearAddress(1)));
    assert_eq!(Memory::parse(&text).unwrap(), m);
}

/// A real image (the header's lengths are what `decode_region` trims to).
fn policy_image() -> Vec<u8> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../policies/graph-3.kpol");
    std::fs::read(path).expect("the shipped graph-3 image")
}

/// `text` with its end-of-file record replaced by `lines` and then the record again.
fn before_eof(text: &str, lines: &str) -> String {
    text.replace(":00000001FF", &format!("{lines}\n:00000001FF"))
}

#[test]
fn a_policy_hex_decodes_to_its_image_and_nothing_else() {
    let img = policy_image();
    let text = image_hex(&img).unwrap();
    assert_eq!(decode_region(&text).unwrap(), img);
    // Blank lines and CRLF line ends are not records.
    let crlf = format!("\n{}\n\n", text.replace('\n', "\r\n"));
    assert_eq!(decode_region(&crlf).unwrap(), img);
}

#[test]
fn a_hex_without_an_end_of_file_record_is_refused() {
    let text = image_hex(&policy_image()).unwrap();
    let cut = text.replace(":00000001FF", "");
    assert_eq!(Memory::parse(&cut), Err(HexError::NoEndOfFile));
    let e = decode_region(&cut).unwrap_err();
    assert!(e.to_string().contains("end-of-file"), "{e}");
    // An empty file (as a firmware HEX for `combine`) has none either.
    assert_eq!(Memory::parse(""), Err(HexError::NoEndOfFile));
    assert_eq!(combine("", &[1, 2]), Err(HexError::NoEndOfFile));
    // Cut in the middle: the same.
    let half: String = text.lines().take(5).map(|l| format!("{l}\n")).collect();
    assert_eq!(decode_region(&half), Err(HexError::NoEndOfFile));
}

#[test]
fn a_record_after_the_end_of_file_record_is_refused_with_its_line() {
    let text = image_hex(&policy_image()).unwrap();
    let records = text.lines().count();
    let mut extra = Memory::default();
    extra.insert(0x6000, &[1, 2, 3]);
    let first_extra = extra.to_hex().lines().next().unwrap().to_string();
    for after in [first_extra.as_str(), ":00000001FF"] {
        let bad = format!("{text}\n{after}\n");
        assert_eq!(
            Memory::parse(&bad),
            Err(HexError::AfterEndOfFile { line: records + 2 }),
            "{after}"
        );
        assert!(decode_region(&bad).is_err());
    }
}

#[test]
fn a_bad_checksum_is_refused_everywhere() {
    let text = image_hex(&policy_image()).unwrap();
    // The first record's checksum, off by one.
    let first = text.lines().next().unwrap();
    let sum = u8::from_str_radix(&first[first.len() - 2..], 16).unwrap();
    let broken = format!("{}{:02X}", &first[..first.len() - 2], sum.wrapping_add(1));
    let bad = text.replacen(first, &broken, 1);
    assert!(matches!(
        decode_region(&bad),
        Err(HexError::Record { line: 1, .. })
    ));
    assert!(matches!(
        combine(&bad, &[]),
        Err(HexError::Record { line: 1, .. })
    ));
}

#[test]
fn a_policy_hex_with_data_outside_the_region_is_refused() {
    let img = policy_image();
    let (start, end) = region();
    for (address, first, last) in [
        (0x0000, 0x0000, 0x0003),
        (start - 2, start - 2, start - 1),
        (end, end, end + 3),
        (0x1_0000, 0x1_0000, 0x1_0003),
    ] {
        let mut m = Memory::default();
        m.insert(start, &img);
        m.insert(address, &[0xAA; 4]);
        let text = m.to_hex();
        let e = decode_region(&text).unwrap_err();
        assert_eq!(e, HexError::OutsideRegion { first, last }, "{address:#x}");
        assert!(e.to_string().contains("outside the policy region"), "{e}");
        // As a firmware's HEX it still parses (the data there is the firmware's business).
        assert!(Memory::parse(&text).is_ok());
    }
}

#[test]
fn a_policy_hex_with_data_after_its_image_is_refused() {
    let img = policy_image();
    let (start, _) = region();
    let image_end = start + img.len() as u32;
    // Right after the CRC, and after a gap.
    for at in [image_end, image_end + 100] {
        let mut m = Memory::default();
        m.insert(start, &img);
        m.insert(at, &[0; 3]);
        let e = decode_region(&m.to_hex()).unwrap_err();
        assert_eq!(
            e,
            HexError::AfterImage {
                image: img.len(),
                first: at
            }
        );
        assert!(e.to_string().contains("after the"), "{e}");
    }
    // A cut-short image followed by stray data after a gap: the run is the image.
    let mut m = Memory::default();
    m.insert(start, &img[..40]);
    m.insert(start + 60, &[1]);
    assert_eq!(
        decode_region(&m.to_hex()),
        Err(HexError::AfterImage {
            image: 40,
            first: start + 60
        })
    );
    // Cut short with nothing after: returned whole for the image parser to refuse.
    let mut m = Memory::default();
    m.insert(start, &img[..40]);
    assert_eq!(decode_region(&m.to_hex()).unwrap(), &img[..40]);
}

#[test]
fn an_address_written_twice_is_refused() {
    let text = image_hex(&policy_image()).unwrap();
    let first = text.lines().next().unwrap().to_string();
    let bad = before_eof(&text, &first);
    let records = text.lines().count();
    assert_eq!(
        Memory::parse(&bad),
        Err(HexError::Rewritten {
            line: records,
            address: KILOBOT_POLICY_ADDR
        })
    );
}

#[test]
fn a_firmware_hex_below_the_region_still_combines() {
    let mut fw = Memory::default();
    fw.insert(0, &image(0x400));
    fw.start.push(Record::StartSegmentAddress { cs: 0, ip: 0 });
    let img = policy_image();
    let merged = combine(&fw.to_hex(), &img).unwrap();
    let m = Memory::parse(&merged).unwrap();
    assert_eq!(m.run_from(0, usize::MAX), image(0x400));
    assert_eq!(m.start, fw.start);
    // The merged file is a firmware HEX, not a policy HEX.
    assert!(matches!(
        decode_region(&merged),
        Err(HexError::OutsideRegion { first: 0, .. })
    ));
}

#[test]
fn every_shipped_policy_hex_is_strict_and_holds_its_kpol() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../policies");
    let mut checked = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "hex") {
            let text = std::fs::read_to_string(&path).unwrap();
            let kpol = std::fs::read(path.with_extension("kpol")).unwrap();
            assert_eq!(decode_region(&text).unwrap(), kpol, "{}", path.display());
            assert_eq!(image_hex(&kpol).unwrap(), text, "{}", path.display());
            checked += 1;
        }
    }
    assert!(checked >= 6, "{checked} HEX files");
}
