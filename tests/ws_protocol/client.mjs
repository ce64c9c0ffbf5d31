// A live-view client on Foxglove's own client library: `@foxglove/ws-protocol`'s FoxgloveClient
// on the `ws` package, offering what that library offers (FoxgloveClient.SUPPORTED_SUBPROTOCOL,
// foxglove.websocket.v1). Used by tests/python/test_live_clients.py.
//
//   node client.mjs URL SECONDS TOPIC...
//
// Subscribes to each TOPIC once advertised and prints one JSON object a line on stdout: `open`
// (the negotiated subprotocol), `serverInfo`, `advertise` (the channels), `message` (topic, log
// time [ns] as a string, payload in base64), `error` (anything the library could not parse or
// the socket reported), then `close` after SECONDS of messages (or 10 s without any).
import wsProtocol from "@foxglove/ws-protocol"; // CommonJS for Node: its exports are the default
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const [url, seconds, ...topics] = process.argv.slice(2);
const print = (event) => process.stdout.write(JSON.stringify(event) + "\n");

const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const subscribed = new Map(); // subscription id -> topic
let finish = setTimeout(() => client.close(), 10_000);

client.on("open", () => print({ event: "open", protocol: ws.protocol }));
client.on("error", (e) => print({ event: "error", message: String(e?.message ?? e) }));
client.on("serverInfo", (info) => print({ event: "serverInfo", info }));
client.on("advertise", (channels) => {
  print({ event: "advertise", channels });
  for (const c of channels) {
    if (topics.includes(c.topic)) {
      subscribed.set(client.subscribe(c.id), c.topic);
    }
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  if (finish !== null && subscribed.size > 0) {
    clearTimeout(finish);
    finish = null;
    setTimeout(() => client.close(), Number(seconds) * 1000);
  }
  const bytes = Buffer.from(data.buffer, data.byteOffset, data.byteLength);
  print({
    event: "message",
    topic: subscribed.get(subscriptionId),
    timestamp: String(timestamp),
    data: bytes.toString("base64"),
  });
});
client.on("close", (e) => {
  print({ event: "close", code: e?.code ?? null });
  process.exit(0);
});
