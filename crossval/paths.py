"""Output paths checked before any computation: every ``crossval`` command that writes calls
``check_output_file`` / ``check_output_dir`` on each path it will write, first.

A path passes when it can be written as asked: a file path is not a directory, no part of
it lies under a regular file, and the folder it goes into (or the nearest existing one, if
it is to be created) accepts a new file -- tried by creating and removing a probe file, so
that read-only mounts, permissions and ACLs are all judged as the later write would be.
Nothing is left behind and no folder is created by the check.
"""

from __future__ import annotations

import errno
import os
import secrets
import stat
import tempfile
from pathlib import Path

#: the prefix of every temporary file crossval's writer makes (``safe_atomic_write``): the
#: leftover cleanup removes these and nothing else (a user's own ``*.tmp`` stays)
TEMP_PREFIX = ".crossval-tmp."
#: the prefix of the probe files of ``check_output_file`` / ``check_output_dir``
PROBE_PREFIX = ".crossval-probe."


class OutputPathError(ValueError):
    """An output path that cannot be written: one line naming the flag, the path and why."""

    def __init__(self, flag: str, path, reason: str):
        self.flag, self.path, self.reason = flag, str(path), reason
        super().__init__(f"{flag} {path}: {reason}")


def _nearest_existing(path: Path, flag: str, shown) -> Path:
    """The nearest existing ancestor of ``path`` (itself excluded); it must be a folder."""
    for parent in path.parents:
        if parent.exists() or parent.is_symlink():
            if not parent.is_dir():
                raise OutputPathError(flag, shown, f"{parent} is not a directory (a file is in "
                                      "the way)")
            return parent
    return Path.cwd()


def _probe(folder: Path, flag: str, shown) -> None:
    """Create and remove a file in ``folder``: the test a real write would face."""
    try:
        fd, name = tempfile.mkstemp(prefix=PROBE_PREFIX, dir=folder)
    except OSError as exc:
        raise OutputPathError(flag, shown, f"folder {folder} is not writable "
                              f"({exc.strerror or type(exc).__name__})") from None
    os.close(fd)
    os.unlink(name)


def _check_name(flag: str, path) -> None:
    """OutputPathError for a path no file system takes: a NUL byte, a name above 255 bytes."""
    text = os.fsdecode(path) if isinstance(path, bytes) else str(path)
    if "\x00" in text:
        raise OutputPathError(flag, repr(text)[:80], "contains a NUL byte")
    if any(len(os.fsencode(part)) > 255 for part in Path(text).parts) or len(text) > 4095:
        raise OutputPathError(flag, text[:60] + "...", "a name longer than 255 bytes, or a "
                              "path longer than 4095: no file system here takes it")


def check_output_file(flag: str, path) -> Path:
    """Raise OutputPathError unless ``path`` can be written as a file (made or replaced).

    An existing ``path`` must be a regular file: a directory, a device (``/dev/null``), a
    FIFO, a socket or a symbolic link (``/dev/stdout`` is one) is refused -- the write
    replaces the file, which would replace the node or the link itself; to write to stdout
    or a pipe, leave the option out where the command offers stdout."""
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise OutputPathError(flag, path, "is not a file name")
    _check_name(flag, path)
    if p.is_dir() and not p.is_symlink():
        raise OutputPathError(flag, path, "is a directory; give a file name")
    st = _lstat(p)
    if st is not None and stat.S_ISLNK(st.st_mode):
        try:
            target = file_kind(os.stat(p).st_mode)
        except OSError:
            target = "nothing (dangling)"
        raise OutputPathError(flag, path, f"is a symbolic link to {target} ({os.readlink(p)}): "
                              "crossval does not write through links; give a regular file")
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OutputPathError(flag, path, f"is {file_kind(st.st_mode)}, not a regular file: "
                              "not replaced; give a regular file")
    folder = p.parent if p.parent.is_dir() else _nearest_existing(p, flag, path)
    if p.exists() and not os.access(p, os.W_OK) and os.geteuid() != 0:
        raise OutputPathError(flag, path, "exists and is not writable")
    _probe(folder, flag, path)
    return p


def check_output_dir(flag: str, path) -> Path:
    """Raise OutputPathError unless ``path`` is, or can be made as, a writable folder (a real
    one: a symbolic link is refused, as crossval writes and deletes only inside real folders)."""
    p = Path(path)
    if str(path) == "":
        raise OutputPathError(flag, path, "is not a folder name")
    _check_name(flag, path)
    st = _lstat(p)
    if st is not None and stat.S_ISLNK(st.st_mode):
        raise OutputPathError(flag, path, f"is a symbolic link ({os.readlink(p)}): crossval "
                              "writes and deletes only inside a real folder; give the folder "
                              "it points to")
    if p.exists() and not p.is_dir():
        raise OutputPathError(flag, path, "exists and is not a directory")
    _probe(p if p.is_dir() else _nearest_existing(p, flag, path), flag, path)
    return p


# == writing and removing without following a link ========================================

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link"))


class UnsafePathError(ValueError):
    """A write or removal refused because it would follow a symbolic link, replace something
    that is not a regular file, or leave the folder it belongs to: one line naming the path."""

    def __init__(self, path, reason: str):
        self.path, self.reason = str(path), reason
        super().__init__(f"{path}: {reason}")


def file_kind(mode: int) -> str:
    """'a directory', 'a FIFO (named pipe)', ... of an ``st_mode``; 'a regular file'."""
    return next((name for test, name in _KINDS if test(mode)), "a regular file")


def _lstat(path) -> os.stat_result | None:
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None
    except NotADirectoryError:
        return None


def check_replaceable(path) -> None:
    """UnsafePathError unless ``path`` is absent or a regular file (not a link to one)."""
    st = _lstat(path)
    if st is None or stat.S_ISREG(st.st_mode):
        return
    if stat.S_ISLNK(st.st_mode):
        raise UnsafePathError(path, f"is a symbolic link (to {os.readlink(path)}): crossval "
                              "does not write or delete through links; give the file itself")
    raise UnsafePathError(path, f"is {file_kind(st.st_mode)}, not a regular file: not replaced")


def _within(root: Path, path: Path) -> list[str]:
    """The components of ``path`` below ``root`` (UnsafePathError if it is not below)."""
    try:
        rel = Path(os.path.normpath(path)).relative_to(os.path.normpath(root))
    except ValueError:
        raise UnsafePathError(path, f"lies outside the folder {root}: not written") from None
    parts = list(rel.parts)
    if not parts or any(p in ("..", ".") for p in parts):
        raise UnsafePathError(path, f"lies outside the folder {root}: not written")
    return parts


def open_dir(root, parts, create: bool = True, follow_root: bool = False) -> int:
    """A file descriptor of the folder ``root/parts...``, each part opened relative to the
    one above with O_NOFOLLOW (a link anywhere below ``root`` is refused, naming it);
    missing parts are made when ``create``. ``root`` itself must not be a link unless
    ``follow_root`` (a folder the user named, not a results folder)."""
    root = Path(root)
    st = _lstat(root)
    if st is not None and stat.S_ISLNK(st.st_mode) and not follow_root:
        raise UnsafePathError(root, f"is a symbolic link (to {os.readlink(root)}): crossval "
                              "writes and deletes only inside a real folder; give the folder "
                              "it points to")
    if st is None and create:
        os.makedirs(root, exist_ok=True)
    flags = os.O_RDONLY | os.O_DIRECTORY | getattr(os, "O_CLOEXEC", 0)
    fd = os.open(root, flags | (0 if follow_root else os.O_NOFOLLOW))
    here = root
    try:
        for part in parts:
            here = here / part
            if create:
                try:
                    os.mkdir(part, 0o755, dir_fd=fd)
                except FileExistsError:
                    pass
            try:
                nfd = os.open(part, flags | os.O_NOFOLLOW, dir_fd=fd)
            except OSError as exc:
                if exc.errno in (errno.ELOOP, errno.ENOTDIR):
                    st = os.stat(part, dir_fd=fd, follow_symlinks=False)
                    raise UnsafePathError(here, f"is {file_kind(st.st_mode)}, not a folder "
                                          "crossval wrote: not written through") from None
                raise
            os.close(fd)
            fd = nfd
    except BaseException:
        os.close(fd)
        raise
    return fd


#: how the temporary file is opened (a seam: the tests make its writes fail as a full disk does)
_fdopen = os.fdopen


def safe_atomic_write(path, writer, mode: str = "w", root=None) -> None:
    """Call ``writer(fh)`` on a new temporary file beside ``path``, then rename it onto
    ``path``: a reader sees the old file or the new one, never half of one; an error or
    Ctrl-C removes the temporary file.

    No link is followed and nothing but a regular file is replaced: ``path`` itself must be
    absent or a regular file; with ``root`` (a results folder) every folder between ``root``
    and ``path`` must be a real folder (a link, or a path outside ``root``, is refused).
    Errors: ``UnsafePathError``; an ``OSError`` of the write (ENOSPC, EROFS, EACCES ...)
    carries ``path`` as its file name."""
    path = Path(path)
    if path.name in ("", ".", ".."):
        raise UnsafePathError(path, "is not a file name")
    if root is None:
        top, parts = path.parent, []
    else:
        top, parts = Path(root), _within(Path(root), path)[:-1]
    try:
        dfd = open_dir(top, parts, follow_root=root is None)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    tmp = None
    try:
        st = _stat_at(path.name, dfd)
        if st is not None and not stat.S_ISREG(st.st_mode):
            check_replaceable(path)           # raises, naming what it is
        tmp = f"{TEMP_PREFIX}{path.name}.{secrets.token_hex(4)}"
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW
                     | getattr(os, "O_CLOEXEC", 0), 0o644, dir_fd=dfd)
        with _fdopen(fd, mode) as fh:
            writer(fh)
        os.replace(tmp, path.name, src_dir_fd=dfd, dst_dir_fd=dfd)
        tmp = None
    except OSError as exc:
        if exc.filename is None or exc.filename == tmp:
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp, dir_fd=dfd)
            except OSError:
                pass
        os.close(dfd)


def _stat_at(name: str, dfd: int) -> os.stat_result | None:
    try:
        return os.stat(name, dir_fd=dfd, follow_symlinks=False)
    except FileNotFoundError:
        return None


def safe_remove(root, path, missing_ok: bool = True) -> bool:
    """Remove the regular file ``path`` below folder ``root`` without following a link
    (a link on the way or at ``path`` is refused, naming it). True if removed."""
    root, path = Path(root), Path(path)
    parts = _within(root, path)
    try:
        dfd = open_dir(root, parts[:-1], create=False)
    except FileNotFoundError:
        if missing_ok:
            return False
        raise
    try:
        st = _stat_at(parts[-1], dfd)
        if st is None:
            if missing_ok:
                return False
            raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), str(path))
        if not stat.S_ISREG(st.st_mode):
            check_replaceable(path)
        os.unlink(parts[-1], dir_fd=dfd)
        return True
    finally:
        os.close(dfd)


def find_unsafe(root, rels=None) -> Path | None:
    """The first symbolic link or non-regular, non-folder entry in folder ``root`` (or in
    its entries ``rels`` only), walked without following links; None when there is none."""
    root = Path(root)
    st = _lstat(root)
    if st is None:
        return None
    if stat.S_ISLNK(st.st_mode):
        return root
    stack = [root / r for r in rels] if rels is not None else [root]
    while stack:
        p = stack.pop()
        st = _lstat(p)
        if st is None:
            continue
        if stat.S_ISDIR(st.st_mode):
            with os.scandir(p) as it:
                stack.extend(Path(e.path) for e in it)
        elif not stat.S_ISREG(st.st_mode):
            return p
    return None


def refuse_unsafe(root, rels=None) -> None:
    """UnsafePathError naming the first link or special file in ``root`` (``find_unsafe``)."""
    bad = find_unsafe(root, rels)
    if bad is None:
        return
    st = os.lstat(bad)
    what = (f"a symbolic link (to {os.readlink(bad)})" if stat.S_ISLNK(st.st_mode)
            else file_kind(st.st_mode))
    raise UnsafePathError(bad, f"is {what} inside the results folder {root}: crossval neither "
                          "writes nor deletes through it; remove it or give --out another "
                          "folder")


def check_input_file(flag: str, path) -> Path:
    """OutputPathError-style one line unless ``path`` is an existing regular file (a link
    to one is fine for reading); a FIFO or a device is refused, it would block or never end."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise OutputPathError(flag, path, "no such file") from None
    except OSError as exc:
        raise OutputPathError(flag, path, exc.strerror or type(exc).__name__) from None
    if not stat.S_ISREG(st.st_mode):
        raise OutputPathError(flag, path, f"is {file_kind(st.st_mode)}, not a regular file")
    return p
