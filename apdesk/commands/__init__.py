"""One ``QUndoCommand`` per user edit (the only Qt-using layer below ``apdesk.qt``)."""
