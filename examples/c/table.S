/* The table file, embedded read-only and 16-byte aligned (the reader needs 4):
 * assemble with -DRG_TABLE_FILE='"path/to/table.rgt"'. */
#ifndef RG_TABLE_FILE
#error "define RG_TABLE_FILE as the quoted path of a table written by railgreen precompute"
#endif
    .section .rodata.rg_example_table, "a"
    .balign 16
    .global rg_example_table
rg_example_table:
    .incbin RG_TABLE_FILE
    .global rg_example_table_end
rg_example_table_end:
    /* no executable stack wanted */
    .section .note.GNU-stack, "", %progbits
