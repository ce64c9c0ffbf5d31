//! The subprotocol the live view negotiates, through raw WebSocket handshakes on loopback:
//! which one it answers for each offer (`foxglove.sdk.v1.1`, then `foxglove.sdk.v1`, then the
//! classic `foxglove.websocket.v1`), and a 400 for an offer of none of them.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use super::{LiveServer, LiveSpec};

/// The status code and `Sec-WebSocket-Protocol` of the server's answer to an upgrade request
/// offering `offer` (no header when `None`).
fn handshake(server: &LiveServer, offer: Option<&str>) -> (u16, Option<String>) {
    let mut s = TcpStream::connect(server.address).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(5)))
        .expect("timeout");
    let protocol = offer.map_or(String::new(), |o| {
        format!("Sec-WebSocket-Protocol: {o}\r\n")
    });
    let request = format!(
        "GET / HTTP/1.1\r\nHost: {}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n{protocol}\r\n",
        server.address
    );
    s.write_all(request.as_bytes()).expect("send");
    let mut answer = Vec::new();
    let mut buf = [0u8; 1024];
    while !answer.windows(4).any(|w| w == b"\r\n\r\n") {
        let n = s.read(&mut buf).expect("read");
        assert!(n > 0, "closed before the answer's headers");
        answer.extend_from_slice(&buf[..n]);
    }
    let text = String::from_utf8_lossy(&answer);
    let status = text
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .expect("status");
    let chosen = text.lines().find_map(|l| {
        let (name, value) = l.split_once(':')?;
        name.eq_ignore_ascii_case("sec-websocket-protocol")
            .then(|| value.trim().to_string())
    });
    (status, chosen)
}

#[test]
fn the_server_chooses_among_the_subprotocols_it_speaks_and_refuses_others() {
    let server = LiveServer::start("127.0.0.1:0".parse().expect("addr"), LiveSpec::default())
        .expect("start");
    for (offer, chosen) in [
        ("foxglove.websocket.v1", "foxglove.websocket.v1"),
        ("foxglove.sdk.v1", "foxglove.sdk.v1"),
        ("foxglove.websocket.v1, foxglove.sdk.v1", "foxglove.sdk.v1"),
        ("foxglove.sdk.v1, foxglove.websocket.v1", "foxglove.sdk.v1"),
        ("unknown, foxglove.websocket.v1", "foxglove.websocket.v1"),
        (
            "foxglove.websocket.v1, foxglove.sdk.v1.1",
            "foxglove.sdk.v1.1",
        ),
    ] {
        assert_eq!(
            handshake(&server, Some(offer)),
            (101, Some(chosen.to_string())),
            "{offer}"
        );
    }
    for offer in [Some("unknown"), Some("foxglove.websocket.v2"), None] {
        assert_eq!(handshake(&server, offer), (400, None), "{offer:?}");
    }
    server.finish();
}
