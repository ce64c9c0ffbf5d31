
#[test]
fn a_chunk_in_the_summary_section_is_an_error_not_an_underflow() {
    // fuzz (mcap_stream): the summary section held an uncompressed chunk whose record runs
    // past its compressed_size; mcap's own chunk reading underflowed its count of bytes left.
    let mut inner = vec![0x03];
    inner.extend_from_slice(&20u64.to_le_bytes());
    inner.extend_from_slice(&[0; 20]);
    let mut body = Vec::new();
    for x in [0u64, 0, 29] {
        body.extend_from_slice(&x.to_le_bytes());
    }
    body.extend_from_slice(&0u32.to_le_bytes());
    body.extend_from_slice(&0u32.to_le_bytes()); // compression ""
    body.extend_from_slice(&9u64.to_le_bytes()); // compressed_size: the record's header only
    body.extend(inner);
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    bytes.push(op::HEADER);
    bytes.extend_from_slice(&8u64.to_le_bytes());
    bytes.extend_from_slice(&[0; 8]);
    let summary_start = bytes.len() as u64;
    bytes.push(op::CHUNK);
    bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
    bytes.extend(body);
    bytes.push(op::FOOTER);
    bytes.extend_from_slice(&20u64.to_le_bytes());
    bytes.extend_from_slice(&summary_start.to_le_bytes());
    bytes.extend_from_slice(&[0; 12]);
    bytes.extend_from_slice(b"\x89MCAP0\r\n");
    let mut rec = Recording::open(Cursor::new(&bytes[..])).unwrap();
    assert!(rec.summary().is_some_and(|s| s.chunk_indexes.is_empty()));
    assert_eq!(read_everything(&bytes), 0);
}
