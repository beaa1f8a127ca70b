// Read an MCAP file with the Foxglove app's own reader (@mcap/core): the indexed reader
// (summary, chunk indexes, message indexes, CRCs) and the streaming reader (every record).
// Prints JSON: per topic the message count, the first and last log time and a checksum of
// the message bytes, for both readers.  Usage: node read_mcap.js FILE.mcap
'use strict';
const fs = require('fs');
const { McapIndexedReader, McapStreamReader } = require('@mcap/core');

function fold(acc, data) {
  let h = acc;
  for (let i = 0; i < data.length; i++) h = (h * 31 + data[i]) >>> 0;
  return h;
}

function add(out, topic, msg) {
  const t = out[topic] || (out[topic] = { count: 0, first: null, last: null, hash: 7 });
  t.count += 1;
  const time = msg.logTime.toString();
  if (t.first === null) t.first = time;
  t.last = time;
  t.hash = fold(t.hash, msg.data);
}

async function main() {
  const path = process.argv[2];
  const fd = fs.openSync(path, 'r');
  const size = BigInt(fs.fstatSync(fd).size);
  const readable = {
    size: async () => size,
    read: async (offset, length) => {
      const buf = Buffer.alloc(Number(length));
      fs.readSync(fd, buf, 0, Number(length), Number(offset));
      return new Uint8Array(buf.buffer, buf.byteOffset, buf.length);
    },
  };
  const indexed = await McapIndexedReader.Initialize({ readable });
  const byIndex = {};
  for await (const msg of indexed.readMessages({ validateCrcs: true })) {
    add(byIndex, indexed.channelsById.get(msg.channelId).topic, msg);
  }
  const stream = new McapStreamReader({ validateCrcs: true });
  stream.append(fs.readFileSync(path));
  const channels = new Map();
  const byStream = {};
  for (let rec; (rec = stream.nextRecord()); ) {
    if (rec.type === 'Channel') channels.set(rec.id, rec.topic);
    if (rec.type === 'Message') add(byStream, channels.get(rec.channelId), rec);
  }
  const stats = indexed.statistics;
  process.stdout.write(JSON.stringify({
    indexed: byIndex, stream: byStream, done: stream.done(),
    statistics: { messageCount: stats.messageCount.toString(), chunkCount: stats.chunkCount },
  }));
}

main().catch((err) => { process.stderr.write(String(err.stack || err) + '\n'); process.exit(1); });
