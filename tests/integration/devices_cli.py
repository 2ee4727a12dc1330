#!/usr/bin/python3
"""`palvol devices` as a commissioning engineer runs it, on an emulated bus: tests/emul/fake_libusb
preloaded (its device list from FAKE_LIBUSB_DEVICES) and a sysfs tree laid out as the kernel does.
Checks each printed row (vendor:product, port, serial, names, nodes, role) against the devices
placed, the missing role, the exit codes, and the refusal of a duplicate binding.

usage: devices_cli.py PALVOL LIBPALVOL_FAKE_LIBUSB_SO
"""
import os
import re
import subprocess
import sys
import tempfile

palvol, fake_so = sys.argv[1], sys.argv[2]
work = tempfile.mkdtemp(prefix="palvol-devices-")
sysfs = os.path.join(work, "sys")


def write(path, text):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.write(text + "\n")


def add_sysfs_device(port_path, serial, manufacturer, product, interfaces):
    """devices/pci.../usbB/B-P/B-P.Q with interface dirs holding video4linux/videoN, the
    bus/usb/devices link and the class/video4linux links, as Linux makes them."""
    bus, ports = port_path.split("-")
    dev = os.path.join(sysfs, "devices/pci0000:00/0000:00:14.0", "usb" + bus)
    chain = bus + "-"
    for i, p in enumerate(ports.split(".")):
        chain += ("." if i else "") + p
        dev = os.path.join(dev, chain)
    os.makedirs(dev)
    write(os.path.join(dev, "serial"), serial)
    write(os.path.join(dev, "manufacturer"), manufacturer)
    write(os.path.join(dev, "product"), product)
    links = os.path.join(sysfs, "bus/usb/devices")
    os.makedirs(links, exist_ok=True)
    os.symlink(os.path.relpath(dev, links), os.path.join(links, port_path))
    cls = os.path.join(sysfs, "class/video4linux")
    os.makedirs(cls, exist_ok=True)
    for number, nodes in interfaces:
        itf = port_path + ":" + number
        for n in nodes:
            node_dir = os.path.join(dev, itf, "video4linux", "video%d" % n)
            write(os.path.join(node_dir, "dev"), "81:%d" % n)
            os.symlink("../../../" + itf, os.path.join(node_dir, "device"))
            os.symlink(os.path.relpath(node_dir, cls), os.path.join(cls, "video%d" % n))


add_sysfs_device("2-1", "8271030", "Intel(R) RealSense(TM)", "Intel RealSense D435", [("1.0", [2, 3]), ("1.3", [4, 5])])
add_sysfs_device("1-1.2", "1209230123", "PrimeSense", "PrimeSense Device", [("1.0", [0])])
add_sysfs_device("1-1.1", "", "Logitech", "Keyboard", [])

devices = os.path.join(work, "devices.txt")
with open(devices, "w") as f:
    f.write("# vid:pid|bus|ports|address|manufacturer|product|serial[|access]\n")
    f.write("8086:0b07|2|1|5|Intel(R) RealSense(TM)|Intel RealSense D435|8271030\n")
    # The udev rule is not installed for this one: libusb cannot open it, sysfs has the strings.
    f.write("1d27:0601|1|1.2|7|PrimeSense|PrimeSense Device|1209230123|access\n")
    f.write("046d:c31c|1|1.1|3|Logitech|Keyboard|\n")

# palvold's own configuration: `palvol devices --config` reads the bindings as the daemon does.
SRC = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
HEAD = '[camera]\nbackend = "devices"\narch_file = "%s/etc/arch/paper.toml"\n' % SRC
TAIL = '[calibration]\nfile = "cal.json"\n[journal]\npath = "%s/j.bin"\n[modbus.tcp]\nport = 0\n' % work
config = os.path.join(work, "arch.toml")
write(config, HEAD + """[[camera.device]]
role = "left"
usb_serial = "1209230123"
[[camera.device]]
role = "top"
usb_port = "2-1"
usb_node = 2
[[camera.device]]
role = "right"
usb_serial = "99999"
""" + TAIL)

env = dict(os.environ, LD_PRELOAD=fake_so, FAKE_LIBUSB_DEVICES=devices)


def run(*args):
    p = subprocess.run([palvol, "devices", "--sysfs", sysfs, *args], env=env, capture_output=True, text=True, timeout=30)
    print("$ palvol devices", " ".join(args), "-> exit", p.returncode)
    print(p.stdout, end="")
    print(p.stderr, end="", file=sys.stderr)
    return p


def rows(out):
    """Table rows keyed by vid:pid: (port, serial, names, nodes, role)."""
    table = {}
    for line in out.splitlines()[1:]:
        m = re.match(r"^([0-9a-f]{4}:[0-9a-f]{4})\s+(\S+)\s+(\S+)\s+(.+? / .+?)\s{2,}(\S+)\s*(\S*)$", line)
        if m:
            table[m.group(1)] = m.groups()[1:]
    return table


failures = []


def expect(cond, what):
    if not cond:
        failures.append(what)


p = run("--config", config)
t = rows(p.stdout)
expect(p.stdout.splitlines()[0].split()[:3] == ["VID:PID", "PORT", "SERIAL"], "header")
expect(set(t) == {"8086:0b07", "1d27:0601"}, "cameras listed, keyboard left out: %s" % sorted(t))
expect(t.get("8086:0b07") == ("2-1", "8271030", "Intel(R) RealSense(TM) / Intel RealSense D435",
                              "/dev/video2,/dev/video3,/dev/video4,/dev/video5", "top[2]"), "RealSense row: %s" % (t.get("8086:0b07"),))
expect(t.get("1d27:0601") == ("1-1.2", "1209230123", "PrimeSense / PrimeSense Device", "/dev/video0", "left"),
       "Xtion row (strings from sysfs): %s" % (t.get("1d27:0601"),))
expect("role right: serial 99999 not attached" in p.stdout, "missing role reported")
expect("strings read from sysfs" in p.stdout, "unreadable device noted")
expect(p.returncode == 3, "exit 3 when a bound camera is missing, got %d" % p.returncode)

p = run("--all")
t = rows(p.stdout)
expect(t.get("046d:c31c", ("",))[0] == "1-1.1", "--all lists the keyboard: %s" % sorted(t))
expect(p.returncode == 0, "--all without config exits 0, got %d" % p.returncode)

dup = os.path.join(work, "dup.toml")
write(dup, HEAD + '[[camera.device]]\nrole = "left"\nusb_serial = "8271030"\n'
           '[[camera.device]]\nrole = "right"\nusb_serial = "8271030"\n' + TAIL)
p = run("--config", dup)
expect(p.returncode == 2, "duplicate binding refused with exit 2, got %d" % p.returncode)
expect("'left' and 'right' are both bound to serial 8271030" in p.stderr, "duplicate names both roles")

bad = os.path.join(work, "bad.toml")
write(bad, HEAD + '[[camera.device]]\nrole = "left"\nusb_port = "1.2"\n' + TAIL)
p = run("--config", bad)
expect(p.returncode == 2 and "bad.toml" in p.stderr and "usb_port" in p.stderr, "malformed port refused naming file and key")

subprocess.run(["rm", "-rf", work])
if failures:
    print("FAILED:\n  " + "\n  ".join(failures), file=sys.stderr)
    sys.exit(1)
print("palvol devices: all checks passed")
