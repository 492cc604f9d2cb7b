//! The host's side through semihosting: the command line, a file to read
//! word by word, standard output and the exit status.

use core::cell::UnsafeCell;

use cortex_m_semihosting::{nr, syscall};

/// The program's command line, as qemu's `-semihosting-config arg=...` gives
/// it (the arguments joined by spaces).
pub struct CommandLine {
    text: [u8; 512],
    len: usize,
}

impl CommandLine {
    pub fn get() -> Result<CommandLine, &'static str> {
        let mut text = [0u8; 512];
        // SYS_GET_CMDLINE writes the text and its length back into the
        // block, hence the cell.
        let block = UnsafeCell::new([text.as_mut_ptr() as usize, text.len() - 1]);
        // SAFETY: the block points to a buffer of the length it states.
        let failed = unsafe { syscall(nr::GET_CMDLINE, &block) };
        if failed != 0 {
            return Err("SYS_GET_CMDLINE failed");
        }
        let len = text.iter().position(|&b| b == 0).unwrap_or(text.len());
        Ok(CommandLine { text, len })
    }

    /// The words of the command line (the first is the program's name).
    pub fn words(&self) -> impl Iterator<Item = &str> {
        core::str::from_utf8(&self.text[..self.len])
            .unwrap_or("")
            .split_ascii_whitespace()
    }
}

/// A host file read in chunks, split into whitespace-separated words.
pub struct Input {
    handle: usize,
    buffer: [u8; 1024],
    start: usize,
    end: usize,
}

/// The longest word [`Input::word`] takes (a 64-bit number in hex is 16).
pub const MAX_WORD: usize = 32;

impl Input {
    pub fn open(path: &str) -> Result<Input, &'static str> {
        let mut name = [0u8; 256];
        if path.len() >= name.len() {
            return Err("input path too long");
        }
        name[..path.len()].copy_from_slice(path.as_bytes());
        // SAFETY: a NUL-terminated name of the stated length, mode 0 ("r").
        let handle = unsafe { syscall!(OPEN, name.as_ptr(), 0usize, path.len()) };
        if handle == usize::MAX {
            return Err("cannot open the input file");
        }
        Ok(Input {
            handle,
            buffer: [0; 1024],
            start: 0,
            end: 0,
        })
    }

    fn byte(&mut self) -> Option<u8> {
        if self.start == self.end {
            let len = self.buffer.len();
            // SAFETY: the buffer is writable for `len` bytes.
            let unread = unsafe { syscall!(READ, self.handle, self.buffer.as_mut_ptr(), len) };
            self.start = 0;
            self.end = len - unread.min(len);
            if self.end == 0 {
                return None;
            }
        }
        self.start += 1;
        Some(self.buffer[self.start - 1])
    }

    /// The next word into `out`, its length; None at the end of the file.
    pub fn word<'a>(&mut self, out: &'a mut [u8; MAX_WORD]) -> Option<&'a str> {
        let mut b = self.byte()?;
        while b.is_ascii_whitespace() {
            b = self.byte()?;
        }
        let mut len = 0;
        while !b.is_ascii_whitespace() {
            if len < MAX_WORD {
                out[len] = b;
            }
            len += 1;
            match self.byte() {
                Some(next) => b = next,
                None => break,
            }
        }
        core::str::from_utf8(&out[..len.min(MAX_WORD)]).ok()
    }
}

impl Drop for Input {
    fn drop(&mut self) {
        // SAFETY: closes the handle this value opened.
        let _ = unsafe { syscall!(CLOSE, self.handle) };
    }
}
