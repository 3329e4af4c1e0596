#!/usr/bin/env python3
"""Per-segment medians of the answers in a trace of the daemon benchmark's latency part.

Reads `perf script -F comm,pid,tid,cpu,time,event,trace` output of sched_switch,
sched_wakeup and raw_syscalls events (bench/trace-latency). An answer is a wake-up of the
process in which a receive is followed by a send: abcd's recvmsg then sendto, a plain-C
controller's read then write. Each process is reported on its own, in the order it started:
the normal scheduling part first, then SCHED_FIFO; in each, the check run's stand-in on
node 1 and its baseline on node 2, then abcd and its baseline."""
import collections
import re
import statistics
import sys

LINE = re.compile(r'^\s*(.+?)\s+(\d+)/(\d+)\s+\[(\d+)\]\s+([\d.]+):\s+(\S+?):?\s+(.*)$')
RECEIVE = {'abcd': 47, 'plain-C': 0}  # recvmsg, read
SEND = {'abcd': 44, 'plain-C': 1}     # sendto, write
WAITS = (7, 271)                   # poll, ppoll
SEGMENTS = ('wake-up to running', 'running to wait return', 'to receive', 'receive',
            'receive to send', 'wake-up to send')


def read_events(path):
    tasks, events = {}, []
    with open(path, errors='replace') as f:
        for line in f:
            m = LINE.match(line)
            if not m:
                continue
            comm, pid, tid, cpu, t, event, rest = m.groups()
            # The name after the last exec: a spawned process first appears under the
            # benchmark's.
            tasks[int(tid)] = (int(pid), comm)
            events.append((float(t), int(cpu), int(tid), event, rest))
    events.sort(key=lambda e: e[0])
    return tasks, events


def call_number(rest):
    m = re.match(r'NR (\d+)', rest)
    return int(m.group(1)) if m else None


def returned(rest):
    m = re.search(r'= (-?\d+)', rest)
    return int(m.group(1)) if m else 0


def analyze(kind, target, events):
    segments = collections.defaultdict(list)
    ran_before = collections.Counter()
    between = collections.Counter()  # other system calls between the receive and the send
    last_wakeup, run = None, None
    for t, _, tid, event, rest in events:
        if event == 'sched:sched_switch':
            m = re.search(r'prev_comm=(.*?) prev_pid=(\d+).*next_comm=(.*?) next_pid=(\d+)', rest)
            if not m:
                continue
            if int(m.group(4)) == target:
                run = {'woken': last_wakeup, 'running': t, 'before': m.group(1)}
            elif int(m.group(2)) == target:
                run = None
        elif event == 'sched:sched_wakeup':
            m = re.search(r' pid=(\d+)', rest)
            if m and int(m.group(1)) == target:
                last_wakeup = t
        elif tid == target and run is not None:
            number = call_number(rest)
            enter = event.endswith('sys_enter')
            if not enter and number in WAITS and 'wait' not in run:
                run['wait'] = t
            elif enter and number == RECEIVE[kind] and 'receive' not in run:
                run['receive'] = t
            elif (not enter and number == RECEIVE[kind] and returned(rest) < 0 and
                  'received' not in run):
                # Nothing received (a blocking receive's timeout, EAGAIN): no answer yet.
                run.pop('receive', None)
            elif not enter and number == RECEIVE[kind] and 'received' not in run:
                # A receive that blocked (plain-C's read) began before the wake-up.
                run.setdefault('receive', run.get('wait', run['running']))
                run['received'] = t
            elif enter and 'received' in run and 'sent' not in run and number != SEND[kind]:
                run.setdefault('between', []).append(number)
            elif enter and number == SEND[kind] and 'received' in run and 'sent' not in run:
                run['sent'] = t
                if run['woken'] is None:
                    continue
                waited = run.get('wait', run['running'])
                values = (run['running'] - run['woken'], waited - run['running'],
                          run['receive'] - waited, run['received'] - run['receive'],
                          t - run['received'], t - run['woken'])
                for name, value in zip(SEGMENTS, values):
                    segments[name].append(value * 1e6)
                ran_before[run['before']] += 1
                between[tuple(run.get('between', []))] += 1
    answers = len(segments['wake-up to send'])
    print(f'{kind} (tid {target}): {answers} answers')
    for name in SEGMENTS:
        v = sorted(segments[name])
        if v:
            print(f'  {name:24s} median {statistics.median(v):7.1f} us'
                  f'  (p25 {v[len(v) // 4]:7.1f}, p75 {v[3 * len(v) // 4]:7.1f})')
    print('  system calls between receive and send:',
          ', '.join(f'{list(k)} {n}' for k, n in between.most_common(4)))
    print('  switched in after:', ', '.join(f'{c} {n}' for c, n in ran_before.most_common(5)))


def main():
    tasks, events = read_events(sys.argv[1])
    first = {}
    calls = collections.Counter()
    for t, _, tid, event, _ in events:
        first.setdefault(tid, t)
        if event.startswith('raw_syscalls'):
            calls[tid] += 1
    daemons = {pid for pid, comm in tasks.values() if comm == 'abcd'}
    targets = []
    for tid, (pid, comm) in tasks.items():
        if tid != pid or calls[tid] < 100:
            continue
        if pid in daemons:
            targets.append(('abcd', tid))
        elif comm == 'abcd_plain_controller'[:15]:  # the kernel keeps 15 characters
            targets.append(('plain-C', tid))
    if not targets:
        print('no abcd or plain-C process in the trace; busiest tasks:')
        for tid, n in calls.most_common(8):
            print(' ', tid, tasks[tid], n)
        sys.exit(1)
    for kind, tid in sorted(targets, key=lambda k: (first[k[1]], k[0])):
        analyze(kind, tid, events)


if __name__ == '__main__':
    main()
