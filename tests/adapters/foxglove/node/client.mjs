// The protocol's reference client, @foxglove/ws-protocol, over `ws`: connects offering
// only its own subprotocol (FoxgloveClient.SUPPORTED_SUBPROTOCOL, "foxglove.websocket.v1"),
// subscribes to the topics named, decodes every message against the schema advertised
// (protobuf: the FileDescriptorSet with protobufjs, as Foxglove's app does; JSON: parsed,
// the schema passed on for the test to check against) and prints one JSON line per event:
//   {"event": "open", "protocol": ...}
//   {"event": "serverInfo", ...the message}
//   {"event": "advertise", "channels": [...]}
//   {"event": "message", "topic", "logTime" (ns, a string), "schemaName", "message"}
//   {"event": "parameterValues", ...the message}
//   {"event": "close", "code"}
// Usage: node client.mjs URL TOPIC[,TOPIC...] [--parameters]
// Exits 0 when the server closes the connection, 1 on any error.

import wsProtocol from "@foxglove/ws-protocol";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol; // a CommonJS package
const [url, topicList, ...flags] = process.argv.slice(2);
const wanted = new Set(topicList.split(","));
const print = (event) =>
  process.stdout.write(
    JSON.stringify(event, (_k, v) => (typeof v === "bigint" ? v.toString() : v)) + "\n",
  );
const fail = (error) => {
  process.stderr.write(`${error?.stack ?? error}\n`);
  process.exit(1);
};

function decoderOf(channel) {
  if (channel.encoding === "protobuf") {
    const bytes = Buffer.from(channel.schema, "base64");
    const root = protobuf.Root.fromDescriptor(descriptor.FileDescriptorSet.decode(bytes));
    const type = root.lookupType(channel.schemaName);
    return (data) =>
      type.toObject(type.decode(data), { longs: String, enums: String, bytes: String });
  }
  if (channel.encoding === "json") {
    const text = new TextDecoder("utf-8", { fatal: true });
    return (data) => JSON.parse(text.decode(data));
  }
  throw new Error(`no decoder for encoding ${channel.encoding} (${channel.topic})`);
}

const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const bySubscription = new Map();

client.on("open", () => print({ event: "open", protocol: ws.protocol }));
client.on("error", fail);
client.on("serverInfo", (info) => {
  print({ event: "serverInfo", ...info });
  if (flags.includes("--parameters")) client.getParameters([], "all");
});
client.on("parameterValues", (values) => print({ event: "parameterValues", ...values }));
client.on("advertise", (channels) => {
  print({ event: "advertise", channels });
  for (const channel of channels) {
    if (!wanted.has(channel.topic)) continue;
    const decode = decoderOf(channel);
    bySubscription.set(client.subscribe(channel.id), { channel, decode });
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const sub = bySubscription.get(subscriptionId);
  if (sub === undefined) fail(new Error(`a message for subscription ${subscriptionId}`));
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  print({
    event: "message",
    topic: sub.channel.topic,
    schemaName: sub.channel.schemaName,
    logTime: timestamp,
    message: sub.decode(bytes),
  });
});
client.on("close", (event) => {
  print({ event: "close", code: event.code });
  process.exit(0);
});
process.on("uncaughtException", fail);
